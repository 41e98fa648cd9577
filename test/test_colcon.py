"""The ``ros2 run`` path: colcon builds the package and its installed entry points start."""
import os
from pathlib import Path
import shutil
import subprocess
import sys
import time

import pytest

from vss_ros.apps.graph import localhost_env

pytestmark = [pytest.mark.ros, pytest.mark.slow]
ROOT = Path(__file__).resolve().parent.parent
PACKAGE_FILES = ('package.xml', 'setup.py', 'setup.cfg', 'resource', 'vss_ros', 'vss_ros_sim',
                 'config', 'launch')


@pytest.fixture(scope='module')
def installed(tmp_path_factory):
    colcon = Path(sys.executable).with_name('colcon')
    if not colcon.exists():
        pytest.fail('colcon is not installed in the venv: run scripts/setup.sh')
    ws = tmp_path_factory.mktemp('ws')
    src = ws / 'src' / 'vss_ros'
    src.mkdir(parents=True)
    for name in PACKAGE_FILES:
        p = ROOT / name
        if p.is_dir():
            shutil.copytree(p, src / name, ignore=shutil.ignore_patterns('__pycache__'))
        else:
            shutil.copy2(p, src / name)
    env = dict(os.environ)
    env['PATH'] = f'{Path(sys.executable).parent}:{env["PATH"]}'
    res = subprocess.run([str(colcon), 'build', '--base-paths', 'src'], cwd=ws, env=env,
                         capture_output=True, text=True, timeout=600)
    assert res.returncode == 0, res.stdout[-3000:] + res.stderr[-3000:]
    return ws / 'install' / 'vss_ros'


def _env(prefix: Path) -> dict:
    env = localhost_env(dict(os.environ))
    site = next((prefix / 'lib').glob('python3*/site-packages'))
    env['PYTHONPATH'] = str(site)          # the installed copy, not the source tree
    env['AMENT_PREFIX_PATH'] = f'{prefix}:{env.get("AMENT_PREFIX_PATH", "")}'.rstrip(':')
    return env


def test_the_installed_copy_is_what_runs(installed, tmp_path):
    res = subprocess.run([sys.executable, '-c', 'import vss_ros.rig as r; '
                          'import vss_ros.estimator as e; import vss_ros.apps.cli; '
                          'print(e.__file__); print(r.DEFAULT_RIG)'], env=_env(installed),
                         cwd=tmp_path, capture_output=True, text=True, timeout=60)
    module, rig = res.stdout.split()
    assert module.startswith(str(installed)) and rig.startswith(str(installed)), res.stdout


def test_every_entry_point_is_installed(installed):
    for name in ('bridge', 'estimator', 'svf', 'controller', 'recorder', 'plant_sim', 'vss'):
        assert (installed / 'lib' / 'vss_ros' / name).exists(), name
    assert (installed / 'share' / 'vss_ros' / 'config' / 'vsaut2.yaml').exists()


@pytest.mark.parametrize('node', ['bridge', 'estimator'])
def test_installed_node_starts(installed, tmp_path, node):
    exe = installed / 'lib' / 'vss_ros' / node
    args = [str(exe), '--ros-args', '-p', f'port:={tmp_path / "ttyNONE"}'] if node == 'bridge' \
        else [str(exe)]
    proc = subprocess.Popen(args, env=_env(installed), cwd=tmp_path, stdout=subprocess.PIPE,
                            stderr=subprocess.STDOUT, text=True)
    time.sleep(4.0)
    alive = proc.poll() is None
    proc.terminate()
    out, _ = proc.communicate(timeout=10)
    assert alive, out
    assert 'Traceback' not in out, out
    if node == 'bridge':
        assert 'does not exist' in out and 'ttyNONE' in out
