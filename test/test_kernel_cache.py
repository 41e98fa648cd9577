"""numba's kernel cache and the guard that drops it when the sources change."""
from pathlib import Path
import subprocess
import sys
import textwrap

from vss_ros.kernel_cache import drop_stale_kernels, STAMP

CALLEE = """
from numba import njit


@njit(cache=True)
def torque():
    return {value}
"""
CALLER = """
from numba import njit

from vss_ros.callee import torque


@njit(cache=True)
def kernel():
    return torque() + 0.0
"""
RUN = """
import sys
sys.path.insert(0, {root!r})
from vss_ros_kernel_cache import drop_stale_kernels
from pathlib import Path
if {guard}:
    drop_stale_kernels(Path({root!r}))
from vss_ros_sim.caller import kernel
print(kernel())
"""


def _tree(root: Path, value: float) -> None:
    for pkg in ('vss_ros', 'vss_ros_sim'):
        (root / pkg).mkdir(exist_ok=True)
        (root / pkg / '__init__.py').write_text('')
    (root / 'vss_ros' / 'callee.py').write_text(CALLEE.format(value=value))
    caller = root / 'vss_ros_sim' / 'caller.py'
    if not caller.exists():
        caller.write_text(CALLER)


def _run(root: Path, guard: bool) -> float:
    # the guard's module copied beside the tree (the tree's own vss_ros is a stand-in)
    src = Path(__file__).resolve().parent.parent / 'vss_ros' / 'kernel_cache.py'
    (root / 'vss_ros_kernel_cache.py').write_text(src.read_text())
    code = textwrap.dedent(RUN.format(root=str(root), guard=guard))
    out = subprocess.run([sys.executable, '-c', code], capture_output=True, text=True,
                         timeout=120, cwd=root)
    assert out.returncode == 0, out.stderr
    return float(out.stdout.split()[-1])


def test_a_changed_callee_is_stale_in_numbas_cache_without_the_guard(tmp_path):
    _tree(tmp_path, 1.0)
    assert _run(tmp_path, guard=False) == 1.0
    _tree(tmp_path, 2.0)                      # only the callee's file changes
    assert _run(tmp_path, guard=False) == 1.0  # numba's cache: the old callee, silently


def test_the_guard_drops_the_cache_when_a_source_changed(tmp_path):
    _tree(tmp_path, 1.0)
    assert _run(tmp_path, guard=True) == 1.0
    assert (tmp_path / 'vss_ros' / '__pycache__' / STAMP).is_file()
    assert list(tmp_path.rglob('*.nbi'))       # cached, and kept while nothing changes
    assert not drop_stale_kernels(tmp_path)
    _tree(tmp_path, 2.0)
    assert _run(tmp_path, guard=True) == 2.0
