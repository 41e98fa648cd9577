"""The link protocol codec: golden frames, round trips, corruption, chunking, fuzzing."""
import json
import math
from pathlib import Path

from hypothesis import given, settings
from hypothesis import strategies as st
import numpy as np
import pytest

from vss_ros.protocol import (
    Command,
    Config,
    ConfigAck,
    crc16,
    decode_frame,
    device_setpoint,
    Enable,
    encode,
    encode_setpoint,
    Error,
    FrameDecoder,
    FrameType,
    Hello,
    HelloRequest,
    Home,
    Packet,
    PROTOCOL_VERSION,
    ProtocolError,
    Sample,
    setpoint_range,
    VersionMismatch,
)

VECTORS = json.loads((Path(__file__).resolve().parent.parent / 'docs' / 'protocol_vectors.json')
                     .read_text())
BODIES = {FrameType.HELLO_REQUEST: HelloRequest(1), FrameType.CONFIG: Config(1, 16, 80, 200),
          FrameType.ENABLE: Enable(1), FrameType.HOME: Home(), FrameType.COMMAND:
          Command(-1234, 32767),
          FrameType.HELLO: Hello(1, 1, 0, 0, 0x56534101, 100000.0, 21008.404296875, 10, 200,
                                 10000, 420000, 1899),
          FrameType.CONFIG_ACK: ConfigAck(1, 16, 80, 200),
          FrameType.SAMPLE: Sample(5000, 1899, -2100, 1023, 0x12, 4),
          FrameType.ERROR: Error(4, 5, 1)}


def packets(items):
    return [i for i in items if isinstance(i, Packet)]


def test_crc16_ccitt_false_check_value():
    assert crc16(b'123456789') == 0x29B1
    assert crc16(b'') == 0xFFFF


def test_golden_sample_frame_byte_by_byte():
    wire = encode(Sample(time_us=5000, q1=1899, q2=-2100, r_raw=1023, status=0x12,
                         last_command=4), seq=2)
    assert wire == bytes([
        0x03,                     # COBS: next zero 3 bytes on
        0x1A,                     # version 1 << 4 | SAMPLE (0xA)
        0x02,                     # seq 2 (low byte) ...
        0x03,                     # COBS: high byte of seq (0x00) replaced; next zero 3 on
        0x88, 0x13,               # device time 5000 us, uint32 LE (high bytes 0x00 stuffed)
        0x01, 0x03, 0x6B, 0x07,   # ... 0x00 0x00 stuffed; q1 = 1899 = 0x076B ...
        0x01, 0x09,               # ... 0x00 0x00 stuffed; next zero 9 bytes on
        0xCC, 0xF7, 0xFF, 0xFF,   # q2 = -2100, int32 LE
        0xFF, 0x03,               # r raw 1023, uint16 LE
        0x12,                     # status: HOMED (2) | ENABLED (0x10)
        0x04,                     # last command seq 4 (low byte; high 0x00 stuffed next)
        0x03, 0xEC, 0xEE,         # COBS code; CRC-16 0xEEEC LE
        0x00,                     # delimiter
    ])


def test_golden_command_frame_byte_by_byte():
    assert encode(Command(u1=-1234, u2=32767), seq=4) == bytes([
        0x03, 0x15, 0x04,         # COBS code; version 1 | COMMAND (0x5); seq 4 (low)
        0x07,                     # COBS code replacing the seq high byte 0x00
        0x2E, 0xFB,               # u1 = -1234, int16 LE
        0xFF, 0x7F,               # u2 = 32767, int16 LE
        0x83, 0xB3,               # CRC-16 0xB383 LE
        0x00])


@pytest.mark.parametrize('vec', VECTORS['frames'], ids=lambda v: v['name'])
def test_shared_golden_vectors(vec):
    """docs/protocol_vectors.json: the vectors the firmware is tested against too."""
    body_cls = {cls.__name__: cls for cls in map(type, BODIES.values())}[vec['type']]
    body = body_cls(**vec['fields'])
    wire = bytes.fromhex(vec['wire'])
    assert encode(body, vec['seq']) == wire
    assert decode_frame(wire[:-1]) == Packet(vec['seq'], body)


@pytest.mark.parametrize('ftype', list(FrameType), ids=lambda t: t.name)
def test_round_trip_every_frame_type(ftype):
    body = BODIES[ftype]
    for seq in (0, 1, 255, 256, 65535):
        wire = encode(body, seq)
        assert wire.count(0) == 1 and wire[-1] == 0
        assert FrameDecoder().feed(wire) == [Packet(seq, body)]


@pytest.mark.parametrize('ftype', list(FrameType), ids=lambda t: t.name)
def test_every_single_bit_flip_is_rejected(ftype):
    wire = encode(BODIES[ftype], 0x1234)
    for i in range(len(wire) - 1):
        for bit in range(8):
            bad = bytearray(wire)
            bad[i] ^= 1 << bit
            out = FrameDecoder().feed(bytes(bad) + b'\x00')
            assert packets(out) == [], f'byte {i} bit {bit} accepted'
            assert all(isinstance(x, ProtocolError) for x in out)


def test_garbage_then_frames_loses_at_most_one():
    rng = np.random.default_rng(1)
    frames = [encode(Sample(5000 * k, k, -k, k % 1024, 0x12, k), k) for k in range(3)]
    for _ in range(500):
        garbage = rng.integers(0, 256, int(rng.integers(1, 80)), dtype=np.uint8).tobytes()
        got = packets(FrameDecoder().feed(garbage + b''.join(frames)))
        assert [p.seq for p in got][-2:] == [1, 2]
        assert len(got) >= 2


def test_any_split_of_the_stream_decodes_the_same():
    stream = b''.join(encode(BODIES[t], k) for k, t in enumerate(FrameType))
    whole = FrameDecoder().feed(stream)
    assert len(whole) == len(FrameType)
    for cut in range(1, len(stream)):
        d = FrameDecoder()
        assert d.feed(stream[:cut]) + d.feed(stream[cut:]) == whole
    d = FrameDecoder()
    assert [x for b in stream for x in d.feed(bytes([b]))] == whole


def test_overlong_frame_is_one_error_and_the_next_frame_survives():
    d = FrameDecoder()
    out = d.feed(b'\x01' * 500 + b'\x00' + encode(Enable(0), 7))
    assert isinstance(out[0], ProtocolError) and 'longer than' in str(out[0])
    assert out[1] == Packet(7, Enable(0))


def test_version_mismatch_names_both_versions():
    import binascii

    from cobs import cobs
    raw = bytes([(2 << 4) | FrameType.SAMPLE]) + b'\x01\x00' + b'\x00' * 17
    raw += binascii.crc_hqx(raw, 0xFFFF).to_bytes(2, 'little')
    with pytest.raises(VersionMismatch, match=r'version 2.*version 1'):
        decode_frame(cobs.encode(raw))
    assert PROTOCOL_VERSION == 1


def test_encode_refuses_out_of_range_fields():
    with pytest.raises(ProtocolError, match='out of range'):
        encode(Command(40000, 0), 0)
    with pytest.raises(ProtocolError, match='sequence'):
        encode(Enable(1), 70000)


@settings(max_examples=2000, deadline=None)
@given(st.lists(st.binary(min_size=0, max_size=80), min_size=50, max_size=50))
def test_fuzz_100k_byte_strings_never_raise(chunks):
    """2000 examples x 50 byte strings = 100k strings, each fed to a decoder and decoded
    as a frame: only the codec's own error, and only Packet/ProtocolError items."""
    d = FrameDecoder()
    for c in chunks:
        for item in d.feed(c):
            assert isinstance(item, (Packet, ProtocolError))
        try:
            decode_frame(c)
        except ProtocolError:
            pass


# setpoint scaling ----------------------------------------------------------------------
def test_scaling_clamps_never_wraps():
    q2 = 4.76e-5
    # the report's overflow: 5 rad/s unscaled is 105042 counts/s, int16 wraps it negative
    assert encode_setpoint(5.0, q2, 1) == (32767, True)
    assert encode_setpoint(-5.0, q2, 1) == (-32767, True)
    assert encode_setpoint(1e6, q2, 16) == (32767, True)
    assert encode_setpoint(-1e6, 1e-5, 1) == (-32767, True)
    n, clamped = encode_setpoint(5.0, q2, 16)
    assert not clamped and abs(n * 16 * q2 - 5.0) <= 0.5 * 16 * q2
    for bad in (math.nan, math.inf, -math.inf):
        with pytest.raises(ProtocolError, match='not a finite number'):
            encode_setpoint(bad, q2, 16)


def test_device_multiplies_back_in_32_bit_and_clamps():
    assert device_setpoint(32767, 65535, 2**31 - 1) == (32767 * 65535, False)
    assert device_setpoint(30000, 16, 420000) == (420000, True)
    assert device_setpoint(-30000, 16, 420000) == (-420000, True)
    assert device_setpoint(-1234, 16, 420000) == (-19744, False)


def test_default_scale_covers_the_drive_range():
    lsb, top = setpoint_range(4.76e-5, 16)
    assert top > 20.0 and lsb < 1e-3        # u2_max up to 20 rad/s, < 1 mrad/s steps
    lsb, top = setpoint_range(1e-5, 1)
    assert top > 0.1 and lsb == 1e-5
