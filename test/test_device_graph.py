"""End to end: the whole graph through bridge + device emulator over a pty, as on plant_sim."""
import json
import os
from pathlib import Path
import re
import subprocess
import sys

import numpy as np
import pytest

from vss_ros.apps.graph import localhost_env
from vss_ros.bag import read_recording
from vss_ros.rig import load_rig

pytestmark = [pytest.mark.ros, pytest.mark.device]
ROOT = Path(__file__).resolve().parent.parent


def _vss(*args, timeout=300):
    env = localhost_env(dict(os.environ))
    return subprocess.run([sys.executable, '-m', 'vss_ros.apps.cli', *args], env=env, cwd=ROOT,
                          capture_output=True, text=True, timeout=timeout)


def test_estimator_over_bridge_and_emulator_converges_and_replays(tmp_path):
    bag = tmp_path / 'live'
    res = _vss('graph', '--device', 'emulator', '--duration', '12', '--record', str(bag))
    assert res.returncode == 0, res.stdout + res.stderr
    out = res.stdout
    assert 'bridge (' in out and 'READY' in res.stderr
    kw = float(re.search(r'final Kw = ([-\d.]+) N/m', out).group(1))
    assert abs(kw - 1000.0) <= 20.0, out                     # within 2 % of the truth
    # the bridge publishes from its own thread: an svf message can come too late for the
    # live estimator (WARN), so the replay may differ during convergence, not at the end
    end = float(re.search(r'; ([-\d.e]+) N/m at the end', out).group(1))
    assert end <= 1.0, out
    link = re.search(r'bridge: (\d+) samples, (\d+) lost on the link, (\d+) skipped by the '
                     r'device, (\d+) bad frames, (\d+) watchdog trips \((\d+) after this host '
                     r'stalled\)', out)
    samples, lost, skipped, bad, trips, stalls = map(int, link.groups())
    assert samples > 2000 and lost == skipped == bad == 0, out  # the link lost none
    # a device watchdog trip only from a stall of this process (the bridge sent no command
    # for half the watchdog: one in a full local run, 145 samples missing in one block), not
    # from the link; the graph re-homed and went on
    assert trips == stalls, out
    # the recording, in the same process: complete but for a host stall (two full test runs
    # here missed 105 and 50 of 2401 samples in one block; the link's counts are above), and
    # the re-homing after a stall's watchdog trip (145 of 2413)
    data = read_recording(bag, load_rig())
    share = 0.025 if trips == 0 else 0.1
    assert data.t.shape[0] > 2000 and data.missing <= share * data.t.shape[0], out


@pytest.mark.slow
def test_recording_over_the_bridge_analyses_like_one_from_plant_sim(tmp_path):
    width = float(np.random.default_rng(7).uniform(0.008, 0.016))   # hidden in the device
    bag = tmp_path / 'backlash'
    res = _vss('graph', '--device', 'emulator', '--duration', '25', '--record', str(bag),
               '--effect', f'backlash:width={width}')
    assert res.returncode == 0, res.stdout + res.stderr
    out = tmp_path / 'a.json'
    res = _vss('analyze', str(bag), '--wall-stiffness', '1000', '--json', str(out))
    assert res.returncode == 0, res.stdout + res.stderr
    result = json.loads(out.read_text())
    assert result['cause'] == 'backlash', res.stdout
    assert result['parameters']['width'] == pytest.approx(width, rel=0.15)
    assert result['gain']['kw_error_extended'] < 0.5 * result['gain']['kw_error_nominal']
