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
