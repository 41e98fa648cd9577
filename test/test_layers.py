"""The layers hold: the core (every module of ``vss_ros`` but ``nodes`` and ``apps``) imports
neither rclpy (nor ROS messages) nor the simulator ``vss_ros_sim``.

The modules are found by walking the package's files, so a new module is covered without a
word; each check is also shown to catch a violation planted in a copied tree.
"""
import ast
import json
from pathlib import Path
import shutil
import subprocess
import sys

ROOT = Path(__file__).resolve().parent.parent
FORBIDDEN = ('rclpy', 'rcl_interfaces', 'sensor_msgs', 'std_msgs', 'diagnostic_msgs',
             'rosgraph_msgs', 'vss_ros_sim')
NOT_CORE = ('vss_ros.nodes', 'vss_ros.apps')


def core_modules(root: Path) -> dict[str, Path]:
    """Dotted name -> file of every core module under ``root/vss_ros``."""
    out = {}
    for f in sorted((root / 'vss_ros').rglob('*.py')):
        parts = f.relative_to(root).with_suffix('').parts
        name = '.'.join(parts[:-1] if parts[-1] == '__init__' else parts)
        if not any(name == p or name.startswith(p + '.') for p in NOT_CORE):
            out[name] = f
    return out


def imported_at_import(root: Path) -> list[str]:
    """Forbidden modules in ``sys.modules`` after a fresh interpreter imported the core."""
    code = ('import importlib, json, sys\n'
            f'sys.path.insert(0, {str(root)!r})\n'
            f'for m in {sorted(core_modules(root))!r}:\n'
            '    importlib.import_module(m)\n'
            'print(json.dumps(sorted(m for m in sys.modules\n'
            f"                       if m.split('.')[0] in {FORBIDDEN!r})))\n")
    proc = subprocess.run([sys.executable, '-c', code], capture_output=True, text=True,
                          timeout=120, cwd=root)
    assert proc.returncode == 0, proc.stderr
    return json.loads(proc.stdout.splitlines()[-1])


def imported_anywhere(root: Path) -> list[str]:
    """``module: name`` for every import statement of a forbidden module in the core's source,
    in functions too (a lazy import runs only when called)."""
    bad = []
    for name, f in core_modules(root).items():
        for node in ast.walk(ast.parse(f.read_text(), str(f))):
            if isinstance(node, ast.Import):
                targets = [a.name for a in node.names]
            elif isinstance(node, ast.ImportFrom) and node.level == 0:
                targets = [node.module]
            else:
                continue
            bad += [f'{name}: {t}' for t in targets if t.split('.')[0] in FORBIDDEN]
    return bad


def test_the_walk_finds_the_core_and_leaves_out_nodes_and_apps():
    names = core_modules(ROOT)
    assert {'vss_ros', 'vss_ros.model', 'vss_ros.effects', 'vss_ros.output_model',
            'vss_ros.analysis.analyze', 'vss_ros.analysis.workflow'} <= set(names)
    assert not [n for n in names if n.startswith(NOT_CORE)]


def test_the_core_imports_no_ros_and_no_simulator():
    assert imported_at_import(ROOT) == []
    assert imported_anywhere(ROOT) == []


def test_a_planted_import_is_caught(tmp_path):
    for pkg in ('vss_ros', 'vss_ros_sim'):
        shutil.copytree(ROOT / pkg, tmp_path / pkg, ignore=shutil.ignore_patterns('__pycache__'))
    # a new module that pulls in the simulator at import, a lazy rclpy in an existing one
    (tmp_path / 'vss_ros' / 'planted.py').write_text('import vss_ros_sim\n')
    rig = tmp_path / 'vss_ros' / 'rig.py'
    rig.write_text(rig.read_text() + '\n\ndef _planted():\n    import rclpy.node\n')
    assert imported_at_import(tmp_path) == ['vss_ros_sim']
    assert sorted(imported_anywhere(tmp_path)) == ['vss_ros.planted: vss_ros_sim',
                                                   'vss_ros.rig: rclpy.node']
