"""The core imports no rclpy (architecture rule 4)."""
import subprocess
import sys

CORE = ['vss_ros.rig', 'vss_ros.model', 'vss_ros.svf', 'vss_ros.ekf', 'vss_ros.update_law',
        'vss_ros.pipeline', 'vss_ros.controller', 'vss_ros.profiles', 'vss_ros.bag',
        'vss_ros.replay', 'vss_ros.settings', 'vss_ros.cli', 'vss_ros.analysis.analyze',
        'vss_ros.analysis.cli', 'vss_ros.analysis.report', 'vss_ros_sim.hidden',
        'vss_ros_sim.scenarios',
        'vss_ros_sim.plant', 'vss_ros.effects', 'vss_ros.output_model']


def test_core_imports_no_rclpy():
    code = ('import sys\n' + ''.join(f'import {m}\n' for m in CORE)
            + "bad = [m for m in sys.modules if m.split('.')[0] in ('rclpy', 'rcl_interfaces', "
              "'sensor_msgs', 'std_msgs')]\nprint(bad)\nsys.exit(1 if bad else 0)\n")
    proc = subprocess.run([sys.executable, '-c', code], capture_output=True, text=True)
    assert proc.returncode == 0, proc.stdout + proc.stderr
