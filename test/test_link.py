"""Host link session against the emulated device, in lockstep (no ROS, no port, no clock)."""
import math

import numpy as np
import pytest

from vss_ros.link import ClockMap, LinkConfig, LinkFault, LinkSession, State
from vss_ros.link_limits import STOP_WITHIN_MS, WATCHDOG_MS_HOST_MAX, WATCHDOG_MS_MIN
from vss_ros.protocol import Command, Enable, encode, Homing
from vss_ros.rig import load_rig, Rig
from vss_ros_sim.device import DeviceCore, DeviceOptions
from vss_ros_sim.plant import S_V1, S_V2

RIG = load_rig()


class Pipe:
    def __init__(self):
        self.buf = bytearray()

    def write(self, data):
        self.buf += data
        return len(data)


class Lockstep:
    """Device and host stepped sample by sample; host time = device time + 1 ms."""

    def __init__(self, rig=RIG, device_rig=None, options=None, config=None):
        self.tx = Pipe()
        self.logs = []
        self.session = LinkSession(rig, self.tx, config,
                                   log=lambda lvl, m: self.logs.append((lvl, m)))
        self.dev = DeviceCore(device_rig or rig, options=options)
        self.k = 0
        self.readings = []
        self.backlog = b''
        self.session.start(self.now)

    @property
    def now(self):
        return self.dev.now + 0.001

    def run(self, seconds, command=None, link=True, host=True):
        """``link`` False: the bytes are lost both ways; ``host`` False: the host is stalled
        (the device's frames wait for it, it sends nothing)."""
        for _ in range(int(round(seconds * self.dev.rate))):
            if link:
                self.dev.receive(bytes(self.tx.buf))
            self.tx.buf.clear()
            out = self.dev.tick()
            now = self.now
            if not host:
                self.backlog += out if link else b''
                continue
            if link:
                self.readings += self.session.receive(self.backlog + out, now)
                self.backlog = b''
            self.session.poll(now)
            if command is not None and self.session.state is State.READY:
                self.session.command(*command, now)
        return self


def test_handshake_homing_ready_and_samples_in_si():
    ls = Lockstep().run(2.0)
    assert ls.session.state is State.READY
    assert ls.session.hello.r_bits == RIG.output_encoder_bits
    t = np.array([r.t for r in ls.readings])
    np.testing.assert_allclose(np.diff(t), RIG.ts, atol=1e-9)     # device spacing kept
    q1 = np.array([r.q1 for r in ls.readings])
    np.testing.assert_allclose(q1, ls.dev.q1_home * RIG.q1_resolution, atol=1e-9)
    assert abs(ls.readings[-1].r) <= 0.02


def test_motion_follows_commands_in_ready_only():
    ls = Lockstep().run(2.0, command=(0.0, 0.5))
    q2 = np.array([r.q2 for r in ls.readings])
    rate = np.polyfit(np.array([r.t for r in ls.readings])[-100:], q2[-100:], 1)[0]
    assert rate == pytest.approx(0.5, rel=0.01)
    assert ls.session.stats.latency                   # command -> sample seen
    p50, _p99 = ls.session.stats.percentiles('latency')
    assert p50 <= 2 * RIG.ts


def test_off_centre_homing_is_repeated_until_centred():
    ls = Lockstep(options=DeviceOptions(off_centre_homings=2)).run(4.0)
    assert ls.session.state is State.READY
    assert ls.session.stats.homing_attempts == 3
    assert sum('homing again' in m for _l, m in ls.logs) == 2
    assert abs(ls.session.last_r) <= 0.02


def test_homing_that_never_centres_ends_in_fault_with_the_reason():
    ls = Lockstep(options=DeviceOptions(off_centre_homings=10)).run(6.0)
    assert ls.session.state is State.FAULT
    assert 'after homing' in ls.session.fault and '3 homing attempts' in ls.session.fault
    assert not ls.dev.enabled


def test_device_of_another_rig_is_refused_naming_the_keys():
    ls = Lockstep(device_rig=RIG.replace(output_encoder_bits=14)).run(0.5)
    assert ls.session.state is State.FAULT
    assert 'output encoder 14 bit' in ls.session.fault and 'rig file' in ls.session.fault


def test_silent_port_is_not_our_device():
    ls = Lockstep()
    with pytest.raises(LinkFault, match='did not answer'):
        ls.run(3.0, link=False)


def test_device_watchdog_stops_within_100_ms_and_latches():
    ls = Lockstep().run(2.0, command=(0.0, 0.5))
    assert ls.session.state is State.READY
    t_silent = ls.dev.now
    for _ in range(40):                        # the host sends nothing for 200 ms
        ls.dev.tick()
        if not ls.dev.enabled:
            break
    assert ls.dev.latched and (ls.dev.now - t_silent) <= 0.100
    ls.dev.tick()
    ls.dev.tick()
    assert ls.dev.plant.s[S_V2] == pytest.approx(0.0, abs=0.05)   # drive lag 4 ms
    ls.dev.receive(encode(Command(1000, 1000), 900))                # still latched
    assert ls.dev.setpoint == (0, 0) and not ls.dev.enabled
    ls.dev.receive(encode(Enable(1), 901))
    assert ls.dev.enabled and not ls.dev.latched


def test_watchdog_trip_makes_the_host_unhomed_and_rehome():
    ls = Lockstep().run(2.0, command=(0.0, 0.3))
    ls.run(0.2, link=False)                    # 200 ms of nothing either way
    ls.run(3.0, command=(0.0, 0.0))
    assert ls.session.stats.watchdog_trips == 1
    assert ls.session.stats.homing_attempts == 2
    trip = [m for _l, m in ls.logs if 'watchdog tripped' in m]
    assert len(trip) == 1 and 'lost on the way' in trip[0], trip    # the host kept sending
    assert ls.session.state is State.READY


def test_watchdog_trip_after_a_host_stall_names_the_host():
    ls = Lockstep().run(2.0, command=(0.0, 0.3))
    ls.run(0.12, host=False)                   # the bridge process stalled for 120 ms
    ls.run(3.0, command=(0.0, 0.0))
    trip = [m for _l, m in ls.logs if 'watchdog tripped' in m]
    assert len(trip) == 1 and 'sent no command for 12' in trip[0], trip
    assert ls.session.state is State.READY


def test_nan_and_absurd_setpoints():
    ls = Lockstep().run(2.0)
    sent, warn = ls.session.command(math.nan, 0.0, ls.now)
    assert sent and 'refused' in warn and ls.session.stats.refused == 1
    assert ls.tx.buf.endswith(encode(Command(0, 0), (ls.session._seq - 1) & 0xFFFF))
    sent, warn = ls.session.command(0.0, 1e6, ls.now)
    assert 'clamped' in warn and ls.session.stats.clamped == 1
    ls.run(0.05)
    assert ls.dev.setpoint[1] == ls.dev.opt.max_rate2       # device clamps to its drive
    assert ls.session.stats.saturated >= 1


def test_clock_map_keeps_spacing_follows_drift_and_unwraps():
    cm = ClockMap(window=1.0)
    rng = np.random.default_rng(0)
    stamps = []
    us = 2**32 - 50_000                       # wraps after 10 samples
    for k in range(4000):
        dev_s = k * 0.005
        host = 100.0 + dev_s * (1 + 50e-6) + 0.0008 + rng.exponential(0.0005)
        stamps.append(cm.stamp((us + k * 5000) & 0xFFFFFFFF, host)[0])
        true = 100.0 + dev_s * (1 + 50e-6)
        assert stamps[-1] - true <= 0.0008 + 0.0005   # lags by little more than the min
    d = np.diff(stamps)
    assert np.all(d > 0)
    assert np.median(d) == pytest.approx(0.005, abs=1e-7)


def test_clock_map_slews_when_a_loaded_host_shifts_the_minimum():
    cm = ClockMap(window=1.0)
    stamps = []
    for k in range(6000):                     # 30 s at 200 Hz
        latency = 0.0008 if k < 1000 else 0.0040    # from 5 s on every frame is 3 ms later
        stamps.append(cm.stamp(k * 5000, 100.0 + k * 0.005 + latency)[0])
    d = np.diff(stamps)
    assert np.all(np.abs(d - 0.005) <= 0.005 * 200e-6 + 1e-9)   # no jump, only a slew
    assert stamps[-1] - (100.0 + 5999 * 0.005) == pytest.approx(0.0040, abs=1e-4)


def test_link_config_validation():
    with pytest.raises(ValueError, match='keepalive'):
        LinkConfig(watchdog_ms=15, keepalive=0.02)
    with pytest.raises(ValueError, match='scale1'):
        LinkConfig(scale1=0)
    with pytest.raises(ValueError, match='positive'):
        LinkConfig(center_tolerance=math.nan)


def test_link_config_refuses_a_watchdog_that_breaks_the_stop_promise():
    assert LinkConfig(watchdog_ms=WATCHDOG_MS_HOST_MAX).watchdog_ms == 95
    for wd in (WATCHDOG_MS_HOST_MAX + 1, 1000):
        with pytest.raises(ValueError, match=rf'stop within {STOP_WITHIN_MS} ms of silence.*'
                           rf'set watchdog_ms to {WATCHDOG_MS_MIN}\.\.95 ms'):
            LinkConfig(watchdog_ms=wd)
    with pytest.raises(ValueError, match='watchdog_ms out of range.*10..95'):
        LinkConfig(watchdog_ms=WATCHDOG_MS_MIN - 1)


def test_a_slower_rig_holds_the_watchdog_to_its_own_cap():
    """One period of 100 Hz is 10 ms: 95 ms would stop the motors 105 ms after the last
    command. The session refuses it, at the start and on a new configuration."""
    slow = RIG.replace(sample_rate=100.0)
    with pytest.raises(ValueError, match=r'10 ms at 100 Hz.*105 ms.*10\.\.90 ms'):
        LinkSession(slow, Pipe(), LinkConfig(watchdog_ms=95))
    session = LinkSession(slow, Pipe(), LinkConfig(watchdog_ms=90))
    with pytest.raises(ValueError, match=r'10\.\.90 ms'):
        session.configure(LinkConfig(watchdog_ms=91), 0.0)
    assert session.cfg.watchdog_ms == 90
    with pytest.raises(ValueError, match='rig sample_rate 300 Hz.*50, 100, 200'):
        LinkSession(RIG.replace(sample_rate=300.0), Pipe())


def test_link_silent_longer_than_the_timeout_is_stale_then_rehomes():
    ls = Lockstep().run(2.0, command=(0.0, 0.3))
    ls.run(0.5, link=False)
    assert ls.session.stale and ls.session.state is State.UNHOMED
    ls.run(3.0)
    assert not ls.session.stale and ls.session.state is State.READY
    assert ls.dev.homing is Homing.HOMED and ls.session.stats.homing_attempts == 2


def test_rig_fixture_is_the_bundled_one():
    assert isinstance(RIG, Rig) and RIG.sample_rate == 200.0
    assert S_V1 == 2


def test_a_device_of_another_protocol_version_is_refused_naming_both():
    import binascii

    from cobs import cobs

    from vss_ros.protocol import FrameType
    tx = Pipe()
    session = LinkSession(RIG, tx)
    session.start(0.0)
    raw = bytes([(2 << 4) | FrameType.HELLO]) + b'\x00\x00' + bytes(31)
    raw += binascii.crc_hqx(raw, 0xFFFF).to_bytes(2, 'little')
    session.receive(cobs.encode(raw) + b'\x00', 0.01)
    assert session.state is State.FAULT
    assert 'version 2' in session.fault and 'version 1' in session.fault
    assert 'firmware' in session.fault


def test_a_trip_while_the_link_is_stale_is_counted():
    """A silence long enough to make the link stale (UNHOMED on the host) also trips the
    device's watchdog: counted when the samples come back showing it."""
    ls = Lockstep().run(2.0, command=(0.0, 0.3))
    assert ls.session.stats.watchdog_trips == 0
    ls.run(0.5, link=False)
    assert ls.dev.latched and ls.session.state is State.UNHOMED
    ls.run(3.0)
    assert ls.session.stats.watchdog_trips == 1 and ls.session.state is State.READY


def test_a_sample_lost_on_the_link_is_counted_once():
    ls = Lockstep().run(2.0, command=(0.0, 0.3))
    before = ls.session.stats.lost
    out = ls.dev.tick()                 # one sample the host never sees
    assert out
    ls.run(0.5, command=(0.0, 0.3))
    assert ls.session.stats.lost - before == 1
    assert ls.session.stats.device_skipped == 0


def test_a_noisy_line_is_named_as_such_in_the_handshake():
    """Frames that arrive but fail their CRC: a vss_ros device behind a noisy line, not a
    foreign device or a wrong baud rate."""
    cfg = LinkConfig(hello_attempts=2, hello_timeout=0.05)
    tx = Pipe()
    session = LinkSession(RIG, tx, cfg)
    session.start(0.0)
    dev = DeviceCore(RIG)
    now = 0.0
    with pytest.raises(LinkFault, match='noisy line') as exc:
        for _ in range(40):
            dev.receive(bytes(tx.buf))
            tx.buf.clear()
            out = bytearray(dev.tick())
            for i in range(3, len(out), 7):           # flip a bit every 7 bytes
                if out[i] not in (0, 1):
                    out[i] ^= 0x02
            now += 0.005
            session.receive(bytes(out), now)
            session.poll(now)
    assert 'not a vss_ros device' not in str(exc.value)
