"""The vss command as a user runs it: simulate a bag, replay it, and its error messages."""
import json
import os
from pathlib import Path
import subprocess
import sys

from conftest import vss
import numpy as np
import pytest

ROOT = Path(__file__).resolve().parent.parent


def test_simulate_then_replay_recovers_the_wall(tmp_path):
    bag = tmp_path / 'rec'
    vss('simulate', '--out', bag, '--duration', 20, '--wall-stiffness', 1000,
        '--drop-rate', 0.02)
    out = vss('replay', bag, '--out', tmp_path / 'est', '--json', tmp_path / 'est.json')
    assert 'kw = ' in out.stdout and 'missing (predicted only)' in out.stdout
    res = json.loads((tmp_path / 'est.json').read_text())
    assert abs(res['kw']['value'] - 1000.0) < 20.0
    assert res['kw']['low95'] <= 1000.0 <= res['kw']['high95']
    assert not res['dw']['identifiable']  # 10 bit: the report could not get Dw either
    assert (tmp_path / 'est.csv').read_text().startswith('t,t_rel,r,r_dot')
    assert (tmp_path / 'est' / 'metadata.yaml').exists()


def test_replay_of_a_14_bit_bag_with_the_10_bit_rig_says_which_keys_differ(tmp_path):
    bag = tmp_path / 'rec'
    vss('simulate', '--out', bag, '--duration', 2, '--rig', ROOT / 'config/vsaut2_14bit.yaml')
    proc = vss('replay', bag, check=False)
    assert proc.returncode == 2
    assert 'rig.output_encoder_bits: 10.0 vs 14.0' in proc.stderr
    assert 'Pass --rig' in proc.stderr


@pytest.mark.parametrize('args,message', [
    (['simulate', '--out', 'x', '--effect', 'gremlins:size=1'], "unknown effect 'gremlins'"),
    (['simulate', '--out', 'x', '--effect', 'backlash:w=1'], 'takes width='),
    (['replay', 'no_such_bag'], 'does not exist'),
    (['replay', 'b', '--rig', 'no_such.yaml'], 'rig file no_such.yaml does not exist'),
    (['simulate', '--out', 'x', '--duration', '-1'], 'duration must be > 0'),
])
def test_bad_input_gets_a_clear_error(tmp_path, args, message):
    proc = subprocess.run([sys.executable, '-m', 'vss_ros.apps.cli', *args], capture_output=True,
                          text=True, cwd=tmp_path,
                          env=dict(os.environ, PYTHONPATH=str(ROOT)), timeout=120)
    assert proc.returncode == 2
    assert message in proc.stderr


def test_csv_keeps_wall_clock_stamps_apart(tmp_path):
    """A bridge recording is stamped with the host clock: every row keeps its own time."""
    from types import SimpleNamespace

    from vss_ros.replay import write_estimates_csv
    n = 400
    t = 1700000001.0 + 0.005 * np.arange(n)
    res = SimpleNamespace(t=t, x=np.zeros((n, 7)), var=np.ones((n, 7)),
                          contact=np.zeros(n, dtype=bool))
    rows = np.loadtxt(write_estimates_csv(tmp_path / 'e.csv', res), delimiter=',',
                      skiprows=1)
    assert np.unique(rows[:, 0]).size == n
    np.testing.assert_allclose(rows[:, 0], t, rtol=0, atol=1e-6)
    np.testing.assert_allclose(rows[:, 1], t - t[0], rtol=0, atol=1e-9)


def test_replay_finds_a_wall_that_is_not_where_the_rig_file_says(tmp_path):
    bag = tmp_path / 'rec'
    vss('simulate', '--out', bag, '--duration', 40, '--profile', 'random', '--seed', 3,
        '--wall-rest', 0.014)                               # the rig file says 0.010 m
    out = vss('replay', bag, '--json', tmp_path / 'a.json').stdout
    tested = json.loads((tmp_path / 'a.json').read_text())
    # the rig file's place is tested on the data: rejected, the offset named, then learnt
    assert tested['wall_place']['rejected'] and 'the data reject the rig file' in out
    assert tested['wall_place']['offset'] == pytest.approx(0.004, abs=0.001)
    assert tested['kw']['low95'] <= 1000.0 <= tested['kw']['high95']
    out = vss('replay', bag, '--wall-rest-std', 0.01, '--json', tmp_path / 'b.json').stdout
    res = json.loads((tmp_path / 'b.json').read_text())
    assert res['kw']['low95'] <= 1000.0 <= res['kw']['high95']
    assert abs(res['kw']['value'] - 1000.0) < 40.0
    assert abs(res['wall_rest']['value'] - 0.014) < 1e-3
    assert 'wall_rest = ' in out and 'truth 0.014' in out and 'wall learnt afresh at' in out
    assert not res['wall_place']['rejected'] and res['wall_place']['width'] == 0.01


def test_a_wall_schedule_is_recorded_as_the_truth_of_each_sample(tmp_path):
    from vss_ros.bag import read_recording, write_recording
    from vss_ros.rig import load_rig
    from vss_ros_sim.plant import simulate, Wall
    rig = load_rig()
    rec = simulate(rig, 4.0, wall=[(0.0, Wall(1000.0, 2.0)), (2.0, Wall(200.0, 5.0, 0.012))])
    data = read_recording(write_recording(tmp_path / 'steps', rig, rec), rig)
    kw, rest = data.truth['kw'], data.truth['wall_rest']
    assert np.all(kw[data.t - data.t[0] < 1.99] == 1000.0)
    assert np.all(kw[data.t - data.t[0] > 2.01] == 200.0)
    assert rest[0] == rig.wall_rest and rest[-1] == 0.012
