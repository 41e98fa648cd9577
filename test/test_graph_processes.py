"""The graph as ``ros2 run`` runs it: every node its own process, at 400 Hz."""
import os
from pathlib import Path
import re
import subprocess
import sys

import pytest
from rosbags.highlevel import AnyReader

from vss_ros.bag import TYPESTORE
from vss_ros.graph import localhost_env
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
    res = subprocess.run([sys.executable, '-m', 'vss_ros.cli', 'graph', '--processes',
                          '--rig', str(rig_file), '--duration', '8', '--record', str(bag)],
                         env=localhost_env(dict(os.environ)), cwd=ROOT, capture_output=True,
                         text=True, timeout=300)
    assert res.returncode == 0, res.stdout + res.stderr
    assert re.search(r'live: \d+ estimates', res.stdout), res.stdout
    rate = 400.0
    joints = _stamps(bag, '/vsa/joint_states')
    est = {round(t * rate) for t in _stamps(bag, '/vsa/estimate')}
    first = min(est)
    expected = [round(t * rate) for t in joints if round(t * rate) >= first][:-5]
    missing = [k for k in expected if k not in est]
    assert len(expected) > 2000
    assert missing == [], f'{len(missing)} of {len(expected)} samples without an estimate'
