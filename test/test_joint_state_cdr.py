"""The raw JointState codec against rclpy's own serialization (both directions)."""
from __future__ import annotations

from hypothesis import given, settings
from hypothesis import strategies as st
import numpy as np
import pytest
from rclpy.serialization import deserialize_message, serialize_message
from sensor_msgs.msg import JointState

from vss_ros.nodes.conversions import joint_state, to_sec
from vss_ros.nodes.joint_state_cdr import (
    CdrError,
    FIELDS,
    JointStateDecoder,
    JointStateEncoder,
)

# ROS strings are UTF-8 and end at a NUL: no NUL inside, no lone surrogates
text = st.text(st.characters(blacklist_characters='\x00', blacklist_categories=('Cs',)),
               max_size=9)
names_st = st.lists(text, min_size=0, max_size=6, unique=True)
finite = st.floats(allow_nan=False, allow_infinity=False, width=64)


@settings(max_examples=150, deadline=None)
@given(names=names_st, fields=st.sets(st.sampled_from(FIELDS)), frame=text,
       t=st.floats(0.0, 2e9), data=st.data())
def test_encoded_bytes_are_what_rclpy_reads(names, fields, frame, t, data):
    fields = [f for f in FIELDS if f in fields]
    values = [np.array(data.draw(st.lists(finite, min_size=len(names), max_size=len(names))))
              for _ in fields]
    raw = JointStateEncoder(names, fields, frame).encode(t, *values)
    msg = deserialize_message(raw, JointState)
    assert list(msg.name) == names and msg.header.frame_id == frame
    assert to_sec(msg.header.stamp) == pytest.approx(t, abs=1e-6)
    for f in FIELDS:
        got = np.array(getattr(msg, f))
        want = values[fields.index(f)] if f in fields else np.zeros(0)
        if not names:
            want = np.zeros(0)
        assert np.array_equal(got, want)


@settings(max_examples=150, deadline=None)
@given(names=st.lists(text, min_size=1, max_size=6, unique=True),
       frame=text, lens=st.tuples(*[st.integers(0, 7)] * 3), data=st.data())
def test_decoder_reads_what_rclpy_writes(names, frame, lens, data):
    arrays = [data.draw(st.lists(finite, min_size=n, max_size=n)) for n in lens]
    msg = joint_state(12.5, names, *arrays)
    msg.header.frame_id = frame
    raw = serialize_message(msg)
    wanted = data.draw(st.lists(st.sampled_from(names), min_size=1, max_size=3))
    for i, f in enumerate(FIELDS):
        dec = JointStateDecoder(wanted, f)
        if lens[i] < len(names):
            with pytest.raises(ValueError, match=f'{f} values for'):
                dec.decode(raw)
            continue
        t, v = dec.decode(raw)
        assert t == 12.5
        assert list(v) == [arrays[i][names.index(w)] for w in wanted]


def test_missing_names_and_bad_bytes_are_refused_with_the_reason():
    raw = serialize_message(joint_state(1.0, ('q1', 'q2'), (1.0, 2.0)))
    with pytest.raises(ValueError, match=r"lack \['r'\]"):
        JointStateDecoder(('r', 'q1')).decode(raw)
    dec = JointStateDecoder(('q2',))
    assert dec.decode(raw)[1][0] == 2.0
    with pytest.raises(CdrError, match='truncated'):
        dec.decode(raw[:30])
    with pytest.raises(CdrError, match='little-endian'):
        dec.decode(b'\x00\x00' + raw[2:])
    # names that change between messages are read afresh
    raw2 = serialize_message(joint_state(2.0, ('q2', 'q1'), (5.0, 6.0)))
    assert dec.decode(raw2)[1][0] == 5.0
    with pytest.raises(ValueError, match='3 values for 2 names'):
        JointStateEncoder(('a', 'b')).encode(0.0, np.zeros(3))
