"""Recordings: round trip through rosbag2 (MCAP and sqlite3) and every bad-bag error path."""
import numpy as np
from numpy.testing import assert_allclose
import pytest

from vss_ros.bag import (
    BagError,
    BagWriter,
    joint_state,
    read_recording,
    TOPIC_COMMAND,
    TOPIC_JOINTS,
    write_recording,
)
from vss_ros.rig import load_rig
from vss_ros_sim.plant import simulate, Wall

RIG = load_rig()


@pytest.fixture(scope='module')
def rec():
    return simulate(RIG, 3.0, wall=Wall(1000.0, 2.0))


@pytest.mark.parametrize('storage', ['mcap', 'sqlite3'])
def test_round_trip_keeps_the_contract_signals(tmp_path, rec, storage):
    path = tmp_path / 'bag'
    with BagWriter(path, RIG, rec.meta, storage=storage) as w:
        for k in range(len(rec.t)):
            t = float(rec.t[k])
            y = rec.y[k]
            w.write(TOPIC_JOINTS, t, joint_state(t, ('q1', 'q2', 'r'), (y[1], y[2], y[0])))
            w.write(TOPIC_COMMAND, t, joint_state(t, ('q1', 'q2'), velocity=rec.u[k]))
    data = read_recording(path, RIG)
    assert_allclose(data.t, rec.t, atol=1e-9)
    assert_allclose(data.y, rec.y, rtol=0, atol=0)
    assert_allclose(data.u, rec.u, rtol=0, atol=0)
    assert data.rig == RIG


def test_joint_order_in_messages_does_not_matter(tmp_path, rec):
    path = tmp_path / 'bag'
    with BagWriter(path, RIG) as w:
        for k in range(len(rec.t)):
            t = float(rec.t[k])
            y = rec.y[k]
            w.write(TOPIC_JOINTS, t, joint_state(t, ('r', 'q2', 'q1'), (y[0], y[2], y[1])))
            w.write(TOPIC_COMMAND, t, joint_state(t, ('q2', 'q1'), velocity=rec.u[k, ::-1]))
    data = read_recording(path, RIG)
    assert_allclose(data.y, rec.y)
    assert_allclose(data.u, rec.u)


def test_missing_samples_become_nan_rows(tmp_path, rec):
    rec2 = simulate(RIG, 3.0)
    rec2.y[[10, 11, 50]] = np.nan
    path = write_recording(tmp_path / 'bag', RIG, rec2)
    data = read_recording(path, RIG)
    assert data.missing == 3
    assert np.isnan(data.y[[10, 11, 50]]).all()
    assert data.truth is not None and 'kw' in data.truth


def test_missing_topic_is_named_with_what_to_do(tmp_path, rec):
    path = tmp_path / 'bag'
    with BagWriter(path, RIG) as w:
        for k in range(20):
            t = float(rec.t[k])
            w.write(TOPIC_JOINTS, t, joint_state(t, ('q1', 'q2', 'r'), (0.02, 0.1, 0.1)))
    with pytest.raises(BagError, match='has no /vsa/command topic.*record both'):
        read_recording(path, RIG)


def test_missing_joint_is_named(tmp_path, rec):
    path = tmp_path / 'bag'
    with BagWriter(path, RIG) as w:
        for k in range(20):
            t = float(rec.t[k])
            w.write(TOPIC_JOINTS, t, joint_state(t, ('q1', 'q2', 'theta'), (0.02, 0.1, 0.1)))
            w.write(TOPIC_COMMAND, t, joint_state(t, ('q1', 'q2'), velocity=(0.0, 0.0)))
    with pytest.raises(BagError, match=r"name the joints \['q1', 'q2', 'theta'\]"):
        read_recording(path, RIG)


def test_non_monotonic_stamps_are_refused(tmp_path):
    path = tmp_path / 'bag'
    stamps = [0.0, 0.005, 0.01, 0.008, 0.015] + [0.02 + 0.005 * i for i in range(10)]
    with BagWriter(path, RIG) as w:
        for i, t in enumerate(stamps):
            # received in order (log time), stamped out of order (header)
            w.write(TOPIC_JOINTS, t, joint_state(t, ('q1', 'q2', 'r'), (0.02, 0.1, 0.1)),
                    log_time=0.005 * i)
            w.write(TOPIC_COMMAND, t, joint_state(t, ('q1', 'q2'), velocity=(0.0, 0.0)))
    with pytest.raises(BagError, match='not increasing at message 3'):
        read_recording(path, RIG)


def test_bag_from_another_rig_is_refused_unless_told(tmp_path, rec):
    other = RIG.replace(name='other', lever_length=0.25)
    path = write_recording(tmp_path / 'bag', other, rec)
    with pytest.raises(BagError, match=r"rig 'other'.*rig.lever_length: 0.2 vs 0.25.*--rig"):
        read_recording(path, RIG)
    assert read_recording(path, RIG, check_rig=False).rig == other


def test_wrong_sample_rate_is_refused(tmp_path, rec):
    path = write_recording(tmp_path / 'bag', RIG, rec)
    with pytest.raises(BagError, match='sampled at 200.0 Hz but the rig file says'):
        read_recording(path, RIG.replace(sample_rate=400.0), check_rig=False)


def test_not_a_bag_and_existing_output_are_refused(tmp_path):
    (tmp_path / 'junk').mkdir()
    with pytest.raises(BagError, match='not a readable rosbag2 bag'):
        read_recording(tmp_path / 'junk', RIG)
    with pytest.raises(BagError, match='never overwritten'):
        BagWriter(tmp_path / 'junk', RIG)


# bags that lost their writer, were cut or damaged ------------------------------------------
WRITER = """
import sys, time
from vss_ros.bag import BagWriter, FLUSH_EVERY, joint_state, TOPIC_COMMAND, TOPIC_JOINTS
from vss_ros.rig import load_rig
rig = load_rig()
w = BagWriter(sys.argv[1], rig, {'source': 'test'}, flush_every=FLUSH_EVERY)
t0 = time.monotonic()
k = 0
print('writing', flush=True)
while True:
    t = k / rig.sample_rate
    while time.monotonic() - t0 < t:
        time.sleep(0.001)
    w.write(TOPIC_JOINTS, 100.0 + t, joint_state(100.0 + t, ('q1', 'q2', 'r'),
                                                 (0.02, 0.001 * k, 0.0)))
    w.write(TOPIC_COMMAND, 100.0 + t, joint_state(100.0 + t, ('q1', 'q2'), velocity=(0, 0)))
    k += 1
"""


def test_a_killed_writer_leaves_a_bag_readable_to_its_last_flush(tmp_path):
    """SIGKILL a process writing a bag in real time: all but the last flush period is read,
    and the note says what was recovered."""
    import os
    import signal
    import subprocess
    import sys
    import time

    from vss_ros.bag import FLUSH_EVERY
    path = tmp_path / 'bag'
    env = dict(os.environ, PYTHONPATH=str(__import__('pathlib').Path(__file__).parents[1]))
    proc = subprocess.Popen([sys.executable, '-c', WRITER, str(path)], stdout=subprocess.PIPE,
                            text=True, env=env)
    assert proc.stdout.readline().strip() == 'writing'
    start = time.monotonic()
    time.sleep(3.0)
    os.kill(proc.pid, signal.SIGKILL)
    ran = time.monotonic() - start
    proc.wait()
    data = read_recording(path, RIG)
    span = data.t[-1] - data.t[0]
    assert ran - span <= FLUSH_EVERY + 0.2, (ran, span)
    assert data.missing == 0
    assert 'unfinished bag: recovered' in data.recovery and 'samples' in data.recovery


def _complete_bag(tmp_path, rec, name='bag'):
    path = tmp_path / name
    write_recording(path, RIG, rec)
    return path


def test_a_bag_cut_in_half_is_read_to_the_cut_saying_what_was_lost(tmp_path, rec):
    path = _complete_bag(tmp_path, rec)
    mcap = path / 'bag.mcap'
    raw = mcap.read_bytes()
    mcap.write_bytes(raw[:len(raw) // 2])
    data = read_recording(path, RIG)
    span = data.t[-1] - data.t[0]
    full = rec.t[-1] - rec.t[0]
    assert 0.3 * full < span < 0.7 * full
    assert 'lost:' in data.recovery and 'of the' in data.recovery   # counted from metadata
    assert_allclose(data.y[:10], rec.y[:10], rtol=0, atol=0)


def test_flipped_bytes_give_a_recovered_bag_or_one_line_never_a_traceback(tmp_path, rec):
    from conftest import vss
    rng = np.random.default_rng(1)
    for trial in range(4):
        path = _complete_bag(tmp_path, rec, f'bag{trial}')
        mcap = path / f'bag{trial}.mcap'
        raw = bytearray(mcap.read_bytes())
        for i in rng.integers(100, len(raw), 200):
            raw[i] ^= 0xFF
        mcap.write_bytes(bytes(raw))
        res = vss('replay', path, check=False)
        assert 'Traceback' not in res.stderr, res.stderr
        if res.returncode == 0:
            assert 'damaged bag: recovered' in res.stderr
        else:
            assert res.returncode == 2 and len(res.stderr.strip().splitlines()) == 1, res.stderr


def test_bag_repair_writes_a_complete_bag(tmp_path, rec):
    from conftest import vss
    from rosbags.highlevel import AnyReader

    from vss_ros.bag import TYPESTORE
    path = _complete_bag(tmp_path, rec)
    mcap = path / 'bag.mcap'
    raw = mcap.read_bytes()
    mcap.write_bytes(raw[:int(len(raw) * 0.8)])
    (path / 'metadata.yaml').unlink()                 # as a recorder killed at once leaves
    res = vss('bag', 'repair', path, tmp_path / 'fixed')
    assert 'recovered' in res.stdout and 'complete bag written' in res.stdout
    with AnyReader([tmp_path / 'fixed'], default_typestore=TYPESTORE) as r:
        n = sum(1 for c, _, _ in r.messages() if c.topic == TOPIC_JOINTS)
    # no metadata: no rig in it, so the rig file is given
    data = read_recording(tmp_path / 'fixed', RIG)
    assert data.recovery == '' and n == np.isfinite(data.y[:, 0]).sum() > len(rec.t) // 2
    assert vss('bag', 'repair', path, tmp_path / 'fixed', check=False).returncode == 2


@pytest.mark.ros
@pytest.mark.slow
def test_a_graph_killed_after_25_s_replays_at_least_24_s(tmp_path):
    """``vss graph --duration 30 --record BAG`` SIGKILLed once it has recorded 25 s of
    samples (the count in the metadata it keeps in step; a loaded host simulates slower
    than real time): ``vss replay`` reads at least 24 s of samples and says it recovered."""
    import os
    import signal
    import subprocess
    import sys
    import time

    from conftest import ROOT, vss
    bag = tmp_path / 'live'
    env = dict(os.environ, PYTHONPATH=str(ROOT))
    proc = subprocess.Popen([sys.executable, '-m', 'vss_ros.apps.cli', 'graph', '--duration',
                             '30', '--record', str(bag)], stdout=subprocess.DEVNULL,
                            stderr=subprocess.DEVNULL, env=env)
    try:
        end = time.monotonic() + 400.0
        while time.monotonic() < end and proc.poll() is None:
            if _recorded(bag / 'metadata.yaml', TOPIC_JOINTS) >= 25 * RIG.sample_rate:
                break
            time.sleep(0.05)
        assert proc.poll() is None, 'the graph ended before it recorded 25 s'
        time.sleep(0.2)                  # beyond the last flush: lost
        os.kill(proc.pid, signal.SIGKILL)
    finally:
        proc.kill()
        proc.wait()
    assert not (bag / 'live.mcap').read_bytes().endswith(b'\x89MCAP0\r\n')   # unfinished
    res = vss('replay', bag)
    assert 'unfinished bag: recovered' in res.stderr
    data = read_recording(bag, RIG)
    assert data.t[-1] - data.t[0] >= 24.0, data.recovery


def _recorded(meta, topic) -> int:
    """Messages of ``topic`` a bag's metadata.yaml counts (0 while it is absent)."""
    from ruamel.yaml import YAML
    try:
        info = YAML(typ='safe').load(meta.read_text())['rosbag2_bagfile_information']
    except Exception:  # noqa: BLE001 - not written yet, or being replaced
        return 0
    return sum(t['message_count'] for t in info['topics_with_message_count']
               if t['topic_metadata']['name'] == topic)
