"""The graph as ``ros2 run`` runs it: every node its own process, at 400 Hz."""
import os
from pathlib import Path
import re
import subprocess
import sys
import time

import pytest
from rosbags.highlevel import AnyReader

from vss_ros.apps.graph import localhost_env
from vss_ros.bag import TYPESTORE
from vss_ros.rig import load_rig, write_rig

pytestmark = [pytest.mark.ros, pytest.mark.slow]
ROOT = Path(__file__).resolve().parent.parent


def _stamps(bag: Path, topic: str) -> list[float]:
    with AnyReader([bag], default_typestore=TYPESTORE) as reader:
        conns = [c for c in reader.connections if c.topic == topic]
        return [m.header.stamp.sec + 1e-9 * m.header.stamp.nanosec
                for c, _t, raw in reader.messages(connections=conns)
                for m in [reader.deserialize(raw, c.msgtype)]]


def test_every_sample_gets_an_estimate_at_400_hz_in_processes(tmp_path):
    rig_file = write_rig(load_rig().replace(sample_rate=400.0, name='vsaut2_400hz'),
                         tmp_path / 'rig400.yaml')
    bag = tmp_path / 'live'
    res = subprocess.run([sys.executable, '-m', 'vss_ros.apps.cli', 'graph', '--processes',
                          '--rig', str(rig_file), '--duration', '8', '--record', str(bag)],
                         env=localhost_env(dict(os.environ)), cwd=ROOT, capture_output=True,
                         text=True, timeout=300)
    assert res.returncode == 0, res.stdout + res.stderr
    assert re.search(r'live: \d+ estimates', res.stdout), res.stdout
    rate = 400.0
    joints = _stamps(bag, '/vsa/joint_states')
    est = {round(t * rate) for t in _stamps(bag, '/vsa/estimate')}
    first = min(est)
    # all but the last 50 ms: the graph's shutdown stops the recorder while the last
    # samples are still on their way through the estimator (a CI run under load lost the
    # estimates of 3 samples 5-8 from the end, none before)
    expected = [round(t * rate) for t in joints if round(t * rate) >= first][:-20]
    missing = [k for k in expected if k not in est]
    assert len(expected) > 2000
    assert missing == [], f'{len(missing)} of {len(expected)} samples without an estimate'


def test_composed_entry_point_at_1_khz_estimates_every_sample(tmp_path):
    """``ros2 run vss_ros composed``: the four nodes in one process; per-node parameters."""
    import numpy as np
    import rclpy
    from sensor_msgs.msg import JointState

    from vss_ros.estimator import State
    from vss_ros.nodes.common import make_executor, PIPELINE_QOS
    rate = 1000.0
    rig_file = write_rig(load_rig().replace(sample_rate=rate, name='vsaut2_1khz'),
                         tmp_path / 'rig1k.yaml')
    env = localhost_env(dict(os.environ))
    plant = tmp_path / 'plant.yaml'     # one node's parameters: a parameter file section
    plant.write_text('/vsa/plant_sim:\n  ros__parameters:\n    start_delay: 3.0\n'
                     '    wall_stiffness: 200.0\n')
    proc = subprocess.Popen([sys.executable, '-m', 'vss_ros.apps.composed', '--source', 'plant',
                             '--ros-args', '-r', '__ns:=/vsa', '-p', f'rig_file:={rig_file}',
                             '--params-file', str(plant)],
                            env=env, cwd=ROOT, stdout=subprocess.DEVNULL,
                            stderr=open(tmp_path / 'composed.log', 'w'))
    os.environ.update(env)
    ctx = rclpy.Context()
    rclpy.init(context=ctx)
    node = rclpy.create_node('composed_probe', context=ctx)
    joints, est = [], {}
    node.create_subscription(JointState, '/vsa/joint_states',
                             lambda m: joints.append(round((m.header.stamp.sec + 1e-9 *
                                                            m.header.stamp.nanosec) * rate)),
                             PIPELINE_QOS)
    node.create_subscription(JointState, '/vsa/estimate',
                             lambda m: est.__setitem__(round((m.header.stamp.sec + 1e-9 *
                                                              m.header.stamp.nanosec) * rate),
                                                       m.position[State.KW]), PIPELINE_QOS)
    ex = make_executor(ctx)
    ex.add_node(node)
    try:
        end = time.monotonic() + 60.0
        while len(joints) < 6000 and time.monotonic() < end and proc.poll() is None:
            ex.spin_once(timeout_sec=0.05)
    finally:
        proc.terminate()
        proc.wait(timeout=10)
        node.destroy_node()
        rclpy.try_shutdown(context=ctx)
    log = (tmp_path / 'composed.log').read_text()[-2000:]
    assert len(joints) >= 6000, log
    first = min(est)
    expected = [k for k in joints if k >= first][:-10]
    missing = [k for k in expected if k not in est]
    assert missing == [], f'{len(missing)} of {len(expected)} samples without an estimate'
    # the plant's section reached the plant: the estimate finds 200 N/m
    kw = np.array([est[k] for k in sorted(est)[-500:]])
    assert abs(np.median(kw) - 200.0) < 10.0, np.median(kw)
