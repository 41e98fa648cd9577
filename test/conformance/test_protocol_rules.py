"""docs/protocol.md, rule by rule, on the wire: the same tests for the emulator and the
firmware in simavr (conftest.py's ``kind``). Timings come from the SAMPLE frames' device
time and from the host's arrival and send times; nothing is read from a device's insides.
"""
from contextlib import contextmanager
import os
import struct
import threading
import time

import numpy as np
import pytest

from .wire_client import (
    BAD_CONFIG,
    BAD_FRAME,
    COMMAND,
    CONFIG,
    CONFIG_ACK,
    dt_us,
    ENABLE,
    ENABLED,
    ERROR,
    FAILED,
    frame,
    HELLO,
    HELLO_REQUEST,
    HOME,
    HOMED,
    HOMING,
    LAYOUT,
    NOT_READY,
    SAMPLE,
    SATURATED,
    UNHOMED,
    UNKNOWN_TYPE,
    VERSION_ERR,
    WATCHDOG,
)

pytestmark = [pytest.mark.device, pytest.mark.slow]

RATES = (50, 100, 200, 250, 400, 500, 1000)     # section 3: the accepted sample rates


def status(s):
    return s.fields[4]


def homing(s):
    return status(s) & 0x03


def error(wire, timeout=1.0):
    return wire.expect(ERROR, timeout=timeout).fields


def start(wire, watchdog_ms=80, rate=200):
    """HELLO, CONFIG -> CONFIG_ACK: the sample stream runs."""
    wire.hello()
    ack = wire.config(1, 16, watchdog_ms, rate)
    assert ack.type == CONFIG_ACK and ack.fields == (1, 16, watchdog_ms, rate), ack
    return ack


@contextmanager
def fed(wire, u=(0, 0), every=0.01):
    """COMMAND(u) every ``every`` s from a thread while the block runs; yields a dict with
    the current setpoint ``u`` (changeable) and the last (seq, time sent)."""
    state = {'u': u, 'last': None}
    stop = threading.Event()

    def run():
        while not stop.is_set():
            state['last'] = wire.send(COMMAND, *state['u'])
            stop.wait(every)
    t = threading.Thread(target=run, daemon=True)
    t.start()
    try:
        yield state
    finally:
        stop.set()
        t.join()


def home(wire, timeout=20.0):
    """ENABLE(1), HOME, keep-alive until a sample shows HOMED; that sample."""
    wire.send(ENABLE, 1)
    with fed(wire):
        wire.mark()
        wire.send(HOME)
        s = wire.expect(SAMPLE, lambda s: homing(s) in (HOMED, FAILED), timeout=timeout)
    assert homing(s) == HOMED, s
    return s


def trip(wire, feed_s=0.25):
    """ENABLE(1), commands for ``feed_s``, then silence until the watchdog trips. Returns
    (echo, tripped, sent): the first sample echoing the last command, the first sample
    showing WATCHDOG, the host time the last command was sent."""
    wire.mark()
    wire.send(ENABLE, 1)
    wire.expect(SAMPLE, lambda s: status(s) & ENABLED and not status(s) & WATCHDOG)
    seq, sent = wire.feed(feed_s)
    echo = wire.expect(SAMPLE, lambda s: s.fields[5] == seq)
    # frames that fail their CRC are not valid commands: they do not feed the watchdog
    for _ in range(3):
        time.sleep(0.01)
        wire.send(COMMAND, 0, 0, crc_ok=False)
    tripped = wire.expect(SAMPLE, lambda s: status(s) & WATCHDOG, timeout=2.0)
    return echo, tripped, sent


# section 2: framing ----------------------------------------------------------------------
def test_hello_answers_with_the_documented_layout(wire):
    h = wire.hello()
    version, major, minor, patch, dev_id, c1, c2, bits, rate, m1, m2, home_count = h.fields
    assert version == 1 and bits in (10, 14) and rate in RATES
    assert abs(c1 - 1e5) < 1 and abs(c2 - 1 / 4.76e-5) < 1
    assert m1 > 0 and m2 > 0
    assert not wire.quiet(0.2) or not wire.received(SAMPLE)   # no stream before CONFIG


def test_sequence_numbers_count_every_frame_sent(wire):
    start(wire)
    time.sleep(0.3)
    wire.send(HOME)                               # an ERROR among the samples
    time.sleep(0.1)
    got = wire.received(since=0)
    seqs = [f.seq for f in got]
    assert len(seqs) > 50
    assert all((b - a) & 0xFFFF == 1 for a, b in zip(seqs, seqs[1:])), seqs


def test_a_sample_is_24_bytes_on_the_wire_with_reserved_bits_zero(wire):
    start(wire)
    before = wire.raw_bytes
    n0 = len(wire.received(since=0))
    time.sleep(0.5)
    n = len(wire.received(since=0)) - n0
    assert n > 50 and wire.raw_bytes - before in range(24 * (n - 1), 24 * (n + 2))
    assert all(status(s) & 0xE0 == 0 for s in wire.received(SAMPLE, since=0))


@pytest.mark.parametrize('damage', ['crc', 'cobs', 'short', 'long_payload'])
def test_a_bad_frame_costs_itself_only_and_is_counted(wire, damage):
    start(wire)
    raw = struct.pack('<BH', 0x13, 7) + b'\x01'
    good = raw + struct.pack('<H', __import__('binascii').crc_hqx(raw, 0xFFFF))
    bad = {'crc': frame(ENABLE, 7, b'\x01', crc_ok=False),
           'cobs': b'\x09\x13\x07\x00',              # a code pointing past the frame
           'short': b'\x03\x13\x07\x00',
           'long_payload': frame(ENABLE, 7, b'\x01\x01')}[damage]
    assert good                                       # the layout the damage starts from
    counts = []
    for _ in range(3):
        wire.mark()
        wire.write(bad)
        code, ftype, detail = error(wire)
        assert (code, ftype) == (BAD_FRAME, 0)
        counts.append(detail)
    assert counts[1] == counts[0] + 1 and counts[2] == counts[1] + 1
    ack = wire.config(1, 16, 80, 200)                  # the next frame is taken
    assert ack.type == CONFIG_ACK


def test_random_garbage_then_a_valid_frame(wire):
    start(wire)
    garbage = bytes(b or 1 for b in os.urandom(100_000))
    for i in range(0, len(garbage), 4000):
        wire.write(garbage[i:i + 4000] + b'\x00' * (i % 3 == 0))
    time.sleep(0.5)
    assert wire.hello().type == HELLO


def test_an_overlong_run_is_dropped_as_one_frame(wire):
    start(wire)
    wire.mark()
    wire.write(b'\x55' * 200 + b'\x00')
    code, _, _ = error(wire)
    assert code == BAD_FRAME
    assert not [e for e in wire.quiet(0.3) if e.type == ERROR]
    assert wire.config().type == CONFIG_ACK


def test_another_version_is_refused_naming_the_frame_type_and_our_version(wire):
    wire.hello()
    wire.mark()
    wire.send(HELLO_REQUEST, 2, version=2)
    assert error(wire) == (VERSION_ERR, HELLO_REQUEST, 1)
    wire.mark()
    wire.send(CONFIG, 1, 16, 80, 200, version=3)
    assert error(wire) == (VERSION_ERR, CONFIG, 1)


# section 3: frames and errors ------------------------------------------------------------
@pytest.mark.parametrize('ftype', [0x0, 0x6, 0x7, 0xC, 0xF])
def test_a_frame_of_an_unknown_type_is_unknown_type(wire, ftype):
    wire.hello()
    wire.mark()
    wire.send(ftype, payload=b'\x00' * 4)
    assert error(wire) == (UNKNOWN_TYPE, ftype, 0)


@pytest.mark.parametrize('ftype', [HELLO, CONFIG_ACK, SAMPLE, ERROR])
def test_a_device_to_host_frame_sent_to_the_device_is_unknown_type(wire, ftype):
    wire.hello()
    wire.mark()
    wire.send(ftype, payload=bytes(struct.calcsize(LAYOUT[ftype])))
    assert error(wire) == (UNKNOWN_TYPE, ftype, 0)


@pytest.mark.parametrize('fields, bad', [
    ((0, 16, 80, 200), 0), ((1, 0, 80, 200), 1), ((1, 16, 9, 200), 2),
    ((1, 16, 1001, 200), 2), ((1, 16, 80, 300), 3), ((1, 16, 80, 0), 3),
    ((0, 0, 0, 0), 0)])
def test_config_out_of_range_is_bad_config_naming_the_first_field(wire, fields, bad):
    wire.hello()
    reply = wire.config(*fields)
    assert reply.type == ERROR and reply.fields == (BAD_CONFIG, CONFIG, bad)


@pytest.mark.parametrize('fields', [(1, 1, 10, 50), (65535, 65535, 1000, 400),
                                    (1, 16, 80, 100), (1, 16, 80, 250)])
def test_config_in_range_is_acknowledged_as_applied(wire, fields):
    wire.hello()
    reply = wire.config(*fields)
    assert reply.type == CONFIG_ACK and reply.fields == fields
    rate = fields[3]
    s = wire.expect(SAMPLE, timeout=1.0)       # the first may end a period of the old rate
    s2 = wire.expect(SAMPLE, timeout=1.0)
    s3 = wire.expect(SAMPLE, timeout=1.0)
    assert dt_us(s2.fields[0], s.fields[0]) <= 1_000_000 // rate + 5000
    assert dt_us(s3.fields[0], s2.fields[0]) == 1_000_000 // rate


@pytest.mark.parametrize('rate', [500, 1000])
def test_a_rate_115200_baud_cannot_carry_is_refused(wire, rate):
    wire.hello()
    reply = wire.config(1, 16, 80, rate)
    assert reply.type == ERROR and reply.fields == (BAD_CONFIG, CONFIG, 3)


def delivered(wire, rate, seconds=3.0):
    """(samples per second by arrival, by device time, samples missing in the sequence)."""
    start(wire, rate=rate)
    wire.expect(SAMPLE)
    first = len(wire.received(since=0))
    time.sleep(seconds)
    got = wire.received(SAMPLE, since=first)
    span_host = got[-1].arrival - got[0].arrival
    span_dev = dt_us(got[-1].fields[0], got[0].fields[0]) * 1e-6
    missing = round(span_dev * rate) + 1 - len(got)
    return (len(got) - 1) / span_host, (len(got) - 1) / span_dev, missing


def test_400_hz_is_delivered_at_115200_baud(wire):
    by_arrival, by_device, missing = delivered(wire, 400)
    assert missing == 0 and abs(by_device - 400) < 0.5
    assert abs(by_arrival - 400) < 400 * 0.02, by_arrival


def test_1_khz_is_delivered_at_1000000_baud(make_device, kind):
    """Every sample, by the device's clock; by the host's only for the emulator: simavr
    runs the firmware slower than real time at 1 kHz and 1 Mbaud (benchmarks/link.py
    prints the rate that arrives)."""
    wire = make_device(baud=1_000_000).wire
    by_arrival, by_device, missing = delivered(wire, 1000)
    assert missing == 0 and abs(by_device - 1000) < 1
    if kind == 'emulator':
        assert abs(by_arrival - 1000) < 1000 * 0.02, by_arrival


def test_command_or_home_while_disabled_is_not_ready_detail_0(wire):
    start(wire)
    wire.mark()
    wire.send(COMMAND, 0, 0)
    assert error(wire) == (NOT_READY, COMMAND, 0)
    wire.send(HOME)
    assert error(wire) == (NOT_READY, HOME, 0)


# section 4: session ----------------------------------------------------------------------
def test_hello_request_stops_the_stream_and_disables(wire):
    start(wire)
    wire.send(ENABLE, 1)
    with fed(wire):
        wire.expect(SAMPLE, lambda s: status(s) & ENABLED)
        wire.hello()
        time.sleep(0.05)
        assert not wire.received(SAMPLE)
        wire.config()
        s = wire.expect(SAMPLE)
        assert not status(s) & ENABLED


def test_homing_and_what_a_new_hello_does_to_it(wire):
    start(wire)
    s = home(wire)
    assert abs(s.fields[1] - wire.hello().fields[11]) <= 2     # q1 at its homing count
    # HOMED survives a HELLO_REQUEST (the counters stay referenced)
    start(wire)
    assert homing(wire.expect(SAMPLE)) == HOMED
    # homing in progress does not: it ends UNHOMED
    wire.send(ENABLE, 1)
    with fed(wire):
        wire.mark()
        wire.send(HOME)
        wire.expect(SAMPLE, lambda s: homing(s) == HOMING)
        start(wire)
    s = wire.expect(SAMPLE)
    assert homing(s) == UNHOMED and not status(s) & ENABLED


def test_setpoints_clamp_saturate_and_echo_the_command(wire):
    start(wire, rate=200)
    home(wire)
    wire.send(ENABLE, 1)
    with fed(wire, u=(0, 0)) as f:
        time.sleep(0.1)
        s = wire.expect(SAMPLE, lambda s: status(s) & ENABLED)
        assert not status(s) & SATURATED
        f['u'] = (0, 32767)            # 32767 * 16 counts/s: beyond the drive limit
        time.sleep(0.05)
        got = wire.quiet(0.1)
        assert any(status(s) & SATURATED for s in got if s.type == SAMPLE)
        f['u'] = (0, 0)
        time.sleep(0.05)
        got = [s for s in wire.quiet(0.1) if s.type == SAMPLE]
        assert got and not any(status(s) & SATURATED for s in got)
        wire.mark()
        s = wire.expect(SAMPLE)
        seq, _ = f['last']
        # echoes a recent command: at most 3 behind the last the feeder sent (or the one it
        # is sending: its sequence is noted once the frame is written)
        behind = ((seq - s.fields[5] + 0x8000) & 0xFFFF) - 0x8000
        assert -1 <= behind <= 3, (seq, s.fields[5])


# section 6: watchdog ---------------------------------------------------------------------
@pytest.mark.parametrize('watchdog_ms', [80, 200])
def test_the_watchdog_trips_neither_early_nor_late(wire, watchdog_ms):
    """After the last valid COMMAND (frames failing their CRC do not count) the first
    sample showing WATCHDOG comes ``watchdog_ms`` of device time after the sample that
    echoes it (the period divides watchdog_ms, so exactly), and not before ``watchdog_ms``
    of host time has passed since the command was sent."""
    rate = 200
    start(wire, watchdog_ms=watchdog_ms, rate=rate)
    period_us = 1_000_000 // rate
    for _ in range(3):
        echo, tripped, sent = trip(wire)
        d = dt_us(tripped.fields[0], echo.fields[0])
        assert watchdog_ms * 1000 - period_us < d < watchdog_ms * 1000 + period_us, d
        assert d == watchdog_ms * 1000, d
        # (a device running late on a loaded host may catch up by a little)
        assert tripped.arrival - sent >= watchdog_ms * 1e-3 - 2e-3
        assert not status(tripped) & ENABLED
        # the sample before the trip was still enabled: the trip is the first
        prev = [s for s in wire.received(SAMPLE, since=0)
                if dt_us(tripped.fields[0], s.fields[0]) == period_us]
        assert prev and status(prev[0]) & ENABLED and not status(prev[0]) & WATCHDOG


def test_only_enable_1_clears_the_latch(wire):
    start(wire)
    trip(wire)
    wire.send(ENABLE, 0)
    wire.mark()
    time.sleep(0.1)
    assert all(status(s) & WATCHDOG for s in wire.received(SAMPLE)), 'ENABLE(0) cleared it'
    start(wire)                                        # a new session keeps it too
    wire.mark()
    time.sleep(0.1)
    got = wire.received(SAMPLE)
    assert got and all(status(s) & WATCHDOG for s in got), 'HELLO_REQUEST cleared it'
    wire.send(ENABLE, 1)
    with fed(wire):
        s = wire.expect(SAMPLE, lambda s: not status(s) & WATCHDOG)
    assert status(s) & ENABLED


def test_home_or_command_while_latched_is_not_ready_detail_1(wire):
    start(wire)
    trip(wire)
    wire.mark()
    wire.send(HOME)
    assert error(wire) == (NOT_READY, HOME, 1)
    wire.send(COMMAND, 0, 0)
    assert error(wire) == (NOT_READY, COMMAND, 1)


def test_a_trip_ends_homing_unhomed(wire):
    start(wire)
    wire.send(ENABLE, 1)
    with fed(wire):
        wire.mark()
        wire.send(HOME)
        wire.expect(SAMPLE, lambda s: homing(s) == HOMING)
    s = wire.expect(SAMPLE, lambda s: status(s) & WATCHDOG)
    assert homing(s) == UNHOMED


# rates and device time -------------------------------------------------------------------
def test_a_lower_rate_after_a_higher_one_streams_at_once(wire):
    start(wire, rate=400)
    time.sleep(3.0)
    ack = wire.config(1, 16, 80, 200)
    assert ack.type == CONFIG_ACK
    sent = time.monotonic()
    s = wire.expect(SAMPLE, timeout=1.0)
    assert s.arrival - sent < 0.05
    s2 = wire.expect(SAMPLE, timeout=1.0)
    s3 = wire.expect(SAMPLE, timeout=1.0)
    assert dt_us(s2.fields[0], s.fields[0]) <= 5000 + 2500
    assert dt_us(s3.fields[0], s2.fields[0]) == 5000
    t0 = time.monotonic()
    wire.hello(attempts=1)
    assert time.monotonic() - t0 < 0.1


def test_device_time_is_continuous_across_rate_changes(wire):
    """Between consecutive samples around a change the device time advances by no more
    than the old and the new period together, and device time keeps pace with the host's
    clock over the whole run (no jump back or forth)."""
    start(wire, rate=200)
    time.sleep(2.0)
    for rate in (400, 200, 1000 // 10, 250, 200):
        assert wire.config(1, 16, 80, rate).type == CONFIG_ACK
        time.sleep(1.5)
    samples = wire.received(SAMPLE, since=0)
    for a, b in zip(samples, samples[1:]):
        d = dt_us(b.fields[0], a.fields[0])
        assert 2500 <= d <= 15000, (a, b)
    # arrival - device time, its minimum (the fastest frames) at the start and at the end
    dev = np.cumsum([0] + [dt_us(b.fields[0], a.fields[0]) for a, b in
                           zip(samples, samples[1:])]) * 1e-6
    offset = np.array([s.arrival for s in samples]) - dev
    n = len(samples) // 8
    assert abs(offset[-n:].min() - offset[:n].min()) < 0.02, (offset[:n].min(),
                                                              offset[-n:].min())
