"""numba's kernel cache: a kernel whose callee in another module changed is compiled afresh.

A copied tree holds the real ``vss_ros/__init__.py`` and ``kernel_cache.py``, a callee kernel
in ``vss_ros``, a caller in ``vss_ros_sim``, and the same pair in a package of no concern
(``plain``: numba's own cache, the control). Only the callee files are edited between runs.
"""
import json
from pathlib import Path
import shutil
import subprocess
import sys
import textwrap

import pytest

SRC = Path(__file__).resolve().parent.parent / 'vss_ros'
CALLEE = """
from numba import njit


@njit(cache=True)
def torque():
    return {value}
"""
CALLER = """
from numba import njit

from {pkg}.callee import torque


@njit(cache=True)
def kernel():
    return torque() + 0.0
"""
# numba_first: numba's caching module loaded before vss_ros registers its locators
RUN = """
import json
import sys
sys.path.insert(0, {root!r})
if {numba_first}:
    import numba
import vss_ros
from vss_ros_sim.caller import kernel
from plain.caller import kernel as plain
out = {{'ours': kernel(), 'plain': plain(), 'hits': sum(kernel.stats.cache_hits.values()),
       'misses': sum(kernel.stats.cache_misses.values())}}
print(json.dumps(out))
"""


def _tree(root: Path, value: float) -> None:
    """The tree with the callees returning ``value`` (the callers written once)."""
    (root / 'vss_ros').mkdir(exist_ok=True)
    for name in ('__init__.py', 'kernel_cache.py'):
        shutil.copy(SRC / name, root / 'vss_ros' / name)
    for pkg, callee in (('vss_ros_sim', 'vss_ros'), ('plain', 'plain')):
        (root / pkg).mkdir(exist_ok=True)
        (root / pkg / '__init__.py').touch()
        caller = root / pkg / 'caller.py'
        if not caller.exists():
            caller.write_text(CALLER.format(pkg=callee))
    for pkg in ('vss_ros', 'plain'):
        (root / pkg / 'callee.py').write_text(CALLEE.format(value=value))


def _run(root: Path, numba_first: bool) -> dict:
    code = textwrap.dedent(RUN.format(root=str(root), numba_first=numba_first))
    out = subprocess.run([sys.executable, '-c', code], capture_output=True, text=True,
                         timeout=120, cwd=root)
    assert out.returncode == 0, out.stderr
    return json.loads(out.stdout.splitlines()[-1])


def _cache_files(root: Path) -> set:
    return {p.relative_to(root) for p in root.rglob('*.nb[ic]')}


@pytest.mark.parametrize('numba_first', [False, True])
def test_an_edited_callee_recompiles_its_caller_in_another_module(tmp_path, numba_first):
    _tree(tmp_path, 1.0)
    assert _run(tmp_path, numba_first) == {'ours': 1.0, 'plain': 1.0, 'hits': 0, 'misses': 1}
    cached = _cache_files(tmp_path)
    assert any(p.parts[0] == 'vss_ros_sim' for p in cached)   # in the source's __pycache__
    # nothing changed: loaded from the cache
    assert _run(tmp_path, numba_first) == {'ours': 1.0, 'plain': 1.0, 'hits': 1, 'misses': 0}
    _tree(tmp_path, 2.0)                      # only the callees' files change
    got = _run(tmp_path, numba_first)
    assert got['plain'] == 1.0                # numba alone: the old callee, silently
    assert got['ours'] == 2.0 and got['misses'] == 1   # stale for numba, compiled afresh
    assert cached <= _cache_files(tmp_path)   # overwritten, nothing deleted


def test_importing_vss_ros_loads_no_numba_and_touches_no_file(tmp_path):
    _tree(tmp_path, 1.0)
    _run(tmp_path, False)
    _tree(tmp_path, 3.0)                      # the cached kernels are stale now
    before = {p: p.stat().st_mtime_ns for p in tmp_path.rglob('*') if p.is_file()}
    code = (f'import sys; sys.path.insert(0, {str(tmp_path)!r}); import vss_ros; '
            "print('numba' in sys.modules)")
    out = subprocess.run([sys.executable, '-B', '-c', code], capture_output=True, text=True,
                         timeout=60, cwd=tmp_path)     # -B: no bytecode files of its own
    assert out.returncode == 0, out.stderr
    assert out.stdout.split() == ['False']
    assert {p: p.stat().st_mtime_ns for p in tmp_path.rglob('*') if p.is_file()} == before
