"""The host side of the serial link: handshake, homing state machine, scaling, clock, stats.

``LinkSession`` is the bridge's logic without rclpy or pyserial: it is handed a transport
(anything with ``write(bytes)``), fed the received bytes and the host time, and returns the
readings to publish. The bridge node owns the port and a reader thread; tests and
benchmarks drive the same class directly.

Sequence after (re)connecting (every connection is a fresh device):
HELLO_REQUEST -> HELLO (protocol version, encoder counts checked against the rig file)
-> CONFIG -> CONFIG_ACK -> ENABLE -> HOME -> samples until the device reports HOMED ->
the output must be centred (``|r| <= center_tolerance``), else HOME again, up to
``max_homing_attempts`` -> READY (motion commands are forwarded) or FAULT (with the reason).
A watchdog trip, a link that goes silent or a reconnect -> UNHOMED, and with ``auto_home``
the sequence runs again.

Sample times: the device stamps each sample with its own microsecond clock. The host stamp
is ``device_time + offset``, the offset tracking the minimum of ``arrival - device_time``
over the last ``clock_window`` seconds (the fastest frame bounds the true offset from
above; the window lets it follow a drifting crystal), slewed by at most 200 ppm once
settled (``ClockMap``). Stamps so keep the device's sample spacing and lag the sampling
instant by about the link's minimum latency.
"""
from __future__ import annotations

from collections import deque
from dataclasses import dataclass, field
import enum
import math
from typing import Callable, NamedTuple, Protocol

import numpy as np

from vss_ros.link_limits import (
    SAMPLE_BITS,
    SAMPLE_RATE_DEFAULT,
    SAMPLE_RATES,
    SCALE_MAX,
    SCALE_MIN,
    STOP_WITHIN_MS,
    watchdog_max_ms,
    WATCHDOG_MS_DEFAULT,
    WATCHDOG_MS_HOST_MAX,
    WATCHDOG_MS_MIN,
)
from vss_ros.protocol import (
    Command,
    Config,
    ConfigAck,
    Enable,
    encode,
    encode_setpoint,
    Error,
    ErrorCode,
    FrameDecoder,
    Hello,
    HelloRequest,
    Home,
    Homing,
    Packet,
    PROTOCOL_VERSION,
    ProtocolError,
    Sample,
    Status,
    VersionMismatch,
)
from vss_ros.rig import Rig


class Transport(Protocol):
    """What the session writes to (a pyserial ``Serial``, a pty file, a test pipe)."""

    def write(self, data: bytes) -> int | None: ...


class State(enum.Enum):
    DISCONNECTED = 'DISCONNECTED'
    HANDSHAKE = 'HANDSHAKE'
    UNHOMED = 'UNHOMED'
    HOMING = 'HOMING'
    READY = 'READY'
    FAULT = 'FAULT'


class LinkFault(RuntimeError):
    """A condition that needs the user: wrong device, another rig, homing that failed."""


@dataclass(frozen=True)
class LinkConfig:
    """Bridge settings (units in the names' comments; the limits are ``link_limits``'s).

    ``watchdog_ms`` above ``WATCHDOG_MS_HOST_MAX`` is refused: the device would stop the
    motors later than the link promises. ``check_rate`` holds it to a slower rig's cap.
    """

    scale1: int = 1                  # motor-1 counts/s per setpoint LSB
    scale2: int = 16                 # motor-2 counts/s per setpoint LSB
    watchdog_ms: int = WATCHDOG_MS_DEFAULT   # device stops the motors after this silence [ms]
    keepalive: float = 0.02          # [s] longest gap between commands sent while enabled
    command_timeout: float = 0.1     # [s] older user commands are stale: zero is sent
    link_timeout: float = 0.25       # [s] no valid frame for this long: link stale
    hello_timeout: float = 0.5       # [s] per HELLO_REQUEST
    hello_attempts: int = 4
    homing_timeout: float = 10.0     # [s] per homing attempt
    center_tolerance: float = 0.02   # [rad] |r| after homing
    max_homing_attempts: int = 3
    auto_home: bool = True
    clock_window: float = 5.0        # [s] of the sliding minimum of the clock offset

    def __post_init__(self) -> None:
        for name in ('scale1', 'scale2'):
            if not SCALE_MIN <= getattr(self, name) <= SCALE_MAX:
                raise ValueError(f'link {name} out of range: {getattr(self, name)!r}; the '
                                 f'device takes {SCALE_MIN}..{SCALE_MAX} counts/s per LSB')
        if self.watchdog_ms < WATCHDOG_MS_MIN:
            raise ValueError(f'link watchdog_ms out of range: {self.watchdog_ms!r} ms is '
                             f'shorter than the device takes; set {WATCHDOG_MS_MIN}..'
                             f'{WATCHDOG_MS_HOST_MAX} ms')
        if self.watchdog_ms > WATCHDOG_MS_HOST_MAX:
            raise ValueError(self._late_stop(SAMPLE_RATE_DEFAULT, WATCHDOG_MS_HOST_MAX,
                                             ', the cap at that rate and every faster one'))
        for name, ok in (('max_homing_attempts', self.max_homing_attempts >= 1),
                         ('hello_attempts', self.hello_attempts >= 1)):
            if not ok:
                raise ValueError(f'link {name} out of range: {getattr(self, name)!r}')
        for name in ('keepalive', 'command_timeout', 'link_timeout', 'hello_timeout',
                     'homing_timeout', 'center_tolerance', 'clock_window'):
            v = getattr(self, name)
            if not (isinstance(v, (int, float)) and math.isfinite(v) and v > 0.0):
                raise ValueError(f'link {name} must be a positive number, got {v!r}')
        if self.keepalive * 1000.0 >= self.watchdog_ms:
            raise ValueError(f'keepalive {self.keepalive} s must be shorter than the watchdog '
                             f'{self.watchdog_ms} ms')

    def _late_stop(self, rate: float, cap: int, note: str = '') -> str:
        period = 1000.0 / rate
        return (f'link watchdog_ms {self.watchdog_ms} ms breaks the promise that the motors '
                f'stop within {STOP_WITHIN_MS} ms of silence: the device checks its watchdog '
                f'once per sample period ({period:g} ms at {rate:g} Hz), so they would stop '
                f'up to {self.watchdog_ms + period:g} ms after the last command; set '
                f'watchdog_ms to {WATCHDOG_MS_MIN}..{cap} ms{note}')

    def check_rate(self, sample_rate: float) -> None:
        """ValueError unless the device takes ``sample_rate`` [Hz] (the rig file's) and
        this watchdog stops the motors within ``STOP_WITHIN_MS`` at that rate."""
        if sample_rate not in SAMPLE_RATES:
            raise ValueError(f'rig sample_rate {sample_rate:g} Hz is not a rate the device '
                             f'takes; set rig.sample_rate in the rig file to one of '
                             f'{", ".join(map(str, SAMPLE_RATES))} Hz')
        cap = watchdog_max_ms(sample_rate)
        if self.watchdog_ms > cap:
            raise ValueError(self._late_stop(sample_rate, cap))


class Reading(NamedTuple):
    """One sample in SI: host stamp [s], q1 [m], q2 [rad], r [rad]."""

    t: float
    q1: float
    q2: float
    r: float


class ClockMap:
    """Device microseconds (uint32, wrapping) -> host seconds.

    The target offset is the minimum of ``arrival - device_time`` over the last ``window``
    seconds (the fastest frame bounds the true offset from above). For the first ``settle``
    seconds the offset follows it directly; after that it slews towards it by at most
    ``max_slew`` (200 ppm: four times a crystal's tolerance), so the stamps stay monotonic
    and evenly spaced while a loaded host's minimum wanders by milliseconds.
    """

    def __init__(self, window: float, settle: float = 1.0, max_slew: float = 200e-6) -> None:
        self.window, self.settle, self.max_slew = window, settle, max_slew
        self._wins: deque[tuple[float, float]] = deque()   # (device s, offset), offsets rising
        self._last_us: int | None = None
        self._dev = 0.0
        self._dev0: float | None = None
        self._prev: float | None = None
        self.offset = math.nan

    def device_seconds(self, time_us: int) -> float:
        if self._last_us is not None:
            self._dev += ((time_us - self._last_us) & 0xFFFFFFFF) * 1e-6
        else:
            self._dev = time_us * 1e-6
        self._last_us = time_us
        return self._dev

    def stamp(self, time_us: int, arrival: float) -> tuple[float, float]:
        """(host stamp, device seconds) of a sample that arrived at ``arrival``."""
        dev = self.device_seconds(time_us)
        off = arrival - dev
        while self._wins and self._wins[-1][1] >= off:
            self._wins.pop()
        self._wins.append((dev, off))
        while self._wins[0][0] < dev - self.window:
            self._wins.popleft()
        target = self._wins[0][1]
        if self._dev0 is None or dev - self._dev0 < self.settle:
            if self._dev0 is None:
                self._dev0 = dev
            self.offset = target
        else:
            step = self.max_slew * max(dev - self._prev, 0.0)
            self.offset += min(max(target - self.offset, -step), step)
        self._prev = dev
        return dev + self.offset, dev


@dataclass
class LinkStats:
    frames: int = 0              # valid frames received
    samples: int = 0             # samples received
    published: int = 0
    lost: int = 0                # by sequence gaps
    device_skipped: int = 0      # sample periods the device sent nothing for (device time)
    duplicates: int = 0
    reordered: int = 0
    bad_frames: int = 0          # COBS / CRC / length errors
    device_errors: int = 0       # ERROR frames from the device
    saturated: int = 0           # samples with the device's SATURATED bit
    clamped: int = 0             # setpoints clamped on the host
    refused: int = 0             # NaN / inf setpoints refused (zero sent instead)
    watchdog_trips: int = 0
    host_stalls: int = 0         # ... of them after this host sent nothing for half of it
    reconnects: int = 0
    homing_attempts: int = 0
    commands_sent: int = 0
    last_error: str = ''
    latency: deque = field(default_factory=lambda: deque(maxlen=2000), repr=False)  # [s]
    jitter: deque = field(default_factory=lambda: deque(maxlen=2000), repr=False)  # arr.-stamp

    def percentiles(self, which: str) -> tuple[float, float]:
        d = getattr(self, which)
        if not d:
            return math.nan, math.nan
        a = np.fromiter(d, dtype=np.float64)
        return float(np.percentile(a, 50)), float(np.percentile(a, 99))


class LinkSession:
    """One connection to one device, from HELLO to READY; see the module docstring.

    ``receive(data, now)`` -> readings to publish; ``poll(now)`` for timeouts (call it at
    least every few milliseconds); ``command(u1, u2, now)`` for a user setpoint [m/s, rad/s].
    ``now`` is the host time [s] (the clock joint_states are stamped with).
    """

    def __init__(self, rig: Rig, transport: Transport, config: LinkConfig | None = None,
                 log: Callable[[str, str], None] | None = None) -> None:
        self.rig = rig
        self.tx = transport
        self.cfg = config or LinkConfig()
        self.cfg.check_rate(rig.sample_rate)
        self.log = log or (lambda level, msg: None)
        self.stats = LinkStats()
        self.state = State.DISCONNECTED
        self._seq = 0
        self._user: tuple[float, int, int] | None = None   # (time, n1, n2)
        self._sent_at = -math.inf
        self._gaps: deque = deque(maxlen=400)   # (time sent, gap before it [s]) of commands
        self._enabled_at = math.inf             # while enabled: when ENABLE(1) was sent
        self._deadline = math.inf
        self._homing_seen = False
        self._home_sent_at = -math.inf
        self.last_sample: Sample | None = None
        self.last_r = math.nan
        self._forget_device(-math.inf)

    def _forget_device(self, now: float) -> None:
        """Everything that belongs to one connection (a reconnect is a new device)."""
        self.decoder = FrameDecoder()
        self.clock = ClockMap(self.cfg.clock_window)
        self._last_dev: float | None = None
        self._rx_seq: int | None = None
        self._lost_since_sample = 0              # frames lost since the last sample
        self._watchdog_seen = False              # the last sample showed WATCHDOG
        self.crc_errors = 0
        self._pending: dict[int, float] = {}     # command seq -> time sent, oldest first
        self._last_cmd_seen: int | None = None
        self._enabled = False
        self._config_pending = False
        self.stale = False
        self._attempt = 0
        self._hello_tries = 1
        self.hello: Hello | None = None
        self.fault = ''
        self.bytes_in = 0
        self.first_bytes = b''
        self._last_rx = now

    # sending ---------------------------------------------------------------------------
    def _send(self, body, now: float) -> int:
        seq = self._seq
        self._seq = (self._seq + 1) & 0xFFFF
        self.tx.write(encode(body, seq))
        if isinstance(body, Command):
            if self._enabled and self._sent_at >= self._enabled_at:
                self._gaps.append((now, now - self._sent_at))
            self._sent_at = now
            self.stats.commands_sent += 1
            self._pending[seq] = now
            if len(self._pending) > 512:
                self._pending.pop(next(iter(self._pending)))
        return seq

    def start(self, now: float) -> None:
        """A fresh connection: forget the old device and say hello."""
        self._forget_device(now)
        self.state = State.HANDSHAKE
        self._deadline = now + self.cfg.hello_timeout
        self._send(HelloRequest(PROTOCOL_VERSION), now)

    def disconnected(self, reason: str) -> None:
        if self.state is not State.DISCONNECTED:
            self.log('error', f'link lost: {reason}; motion stopped, reconnecting')
        self.state = State.DISCONNECTED
        self._enabled = False
        self.stats.last_error = reason

    def configure(self, config: LinkConfig, now: float) -> None:
        """New settings; scale or watchdog changes are sent to a connected device.
        ValueError (the settings unchanged) for a watchdog too long at the rig's rate."""
        config.check_rate(self.rig.sample_rate)
        old, self.cfg = self.cfg, config
        if self.state not in (State.DISCONNECTED, State.HANDSHAKE) and (
                (old.scale1, old.scale2, old.watchdog_ms)
                != (config.scale1, config.scale2, config.watchdog_ms)):
            self._send_config(now)

    def _send_config(self, now: float) -> None:
        self._config_pending = True
        self._send(Config(self.cfg.scale1, self.cfg.scale2, self.cfg.watchdog_ms,
                          int(round(self.rig.sample_rate))), now)

    def _to_fault(self, reason: str) -> None:
        self.state = State.FAULT
        self.fault = reason
        self.stats.last_error = reason
        self._user = None
        self.log('error', reason)

    def _home(self, now: float) -> None:
        self._attempt += 1
        self.stats.homing_attempts += 1
        self.state = State.HOMING
        self._deadline = now + self.cfg.homing_timeout
        self._homing_seen = False
        self._user = None
        self._request_homing(now)
        self.log('info', f'homing (attempt {self._attempt} of {self.cfg.max_homing_attempts})')

    def _request_homing(self, now: float) -> None:
        self._send(Enable(1), now)
        self._enabled = True
        self._enabled_at = now
        self._send(Command(0, 0), now)
        self._send(Home(), now)
        self._home_sent_at = now

    def home(self, now: float) -> None:
        """Start homing again on request (also leaves FAULT)."""
        if self.state in (State.DISCONNECTED, State.HANDSHAKE):
            return
        self._attempt = 0
        self._home(now)

    def disable(self, now: float) -> None:
        """Stop the motors and disable the drives (UNHOMED until homed again)."""
        if self.state not in (State.DISCONNECTED, State.HANDSHAKE):
            self._send(Command(0, 0), now)
            self._send(Enable(0), now)
            self.state = State.UNHOMED
        self._enabled = False
        self._user = None

    # user commands ---------------------------------------------------------------------
    def command(self, u1: float, u2: float, now: float) -> tuple[bool, str]:
        """A setpoint [m/s, rad/s] from the controller. Returns (sent, warning)."""
        warn = ''
        try:
            n1, c1 = encode_setpoint(u1, self.rig.q1_resolution, self.cfg.scale1)
            n2, c2 = encode_setpoint(u2, self.rig.q2_resolution, self.cfg.scale2)
        except ProtocolError as exc:
            self.stats.refused += 1
            n1 = n2 = 0
            c1 = c2 = False
            warn = f'command ({u1!r}, {u2!r}) refused: {exc}; zero velocity sent instead'
        if c1 or c2:
            self.stats.clamped += 1
            warn = (f'command ({u1:g} m/s, {u2:g} rad/s) clamped to the int16 range of the '
                    f'link (scales {self.cfg.scale1}, {self.cfg.scale2})')
        self._user = (now, n1, n2)
        if self.state is State.READY and not self._config_pending:
            self._send(Command(n1, n2), now)
            return True, warn
        return False, warn

    # receiving -------------------------------------------------------------------------
    def receive(self, data: bytes, now: float) -> list[Reading]:
        if self.bytes_in < 64:
            self.first_bytes += data[:64 - self.bytes_in]
        self.bytes_in += len(data)
        out: list[Reading] = []
        for item in self.decoder.feed(data):
            if isinstance(item, VersionMismatch):
                self._to_fault(str(item))
            elif isinstance(item, ProtocolError):
                self.stats.bad_frames += 1
                self.crc_errors += str(item).startswith('CRC mismatch')
                self.stats.last_error = f'bad frame: {item}'
            else:
                reading = self._packet(item, now)
                if reading is not None:
                    out.append(reading)
        return out

    def _sequence(self, seq: int) -> bool:
        """Count gaps; False for a duplicate or a frame that arrived out of order."""
        if self._rx_seq is not None:
            d = (seq - self._rx_seq) & 0xFFFF
            if d == 0:
                self.stats.duplicates += 1
                return False
            if d > 0x8000:
                self.stats.reordered += 1
                return False
            self.stats.lost += d - 1
            self._lost_since_sample += d - 1
        self._rx_seq = seq
        return True

    def _packet(self, pkt: Packet, now: float) -> Reading | None:
        if not self._sequence(pkt.seq):
            return None
        self.stats.frames += 1
        self._last_rx = now
        if self.stale:
            self.stale = False
            self.log('warn', 'link back')
            if self.state is State.UNHOMED and self.cfg.auto_home:
                self._attempt = 0
                self._home(now)
        body = pkt.body
        if isinstance(body, Hello):
            self._on_hello(body, now)
        elif isinstance(body, ConfigAck):
            self._on_config_ack(body, now)
        elif isinstance(body, Sample):
            return self._on_sample(body, now)
        elif isinstance(body, Error):
            self.stats.device_errors += 1
            try:
                name = ErrorCode(body.code).name
            except ValueError:
                name = f'code {body.code}'
            self.stats.last_error = (f'device error {name} (frame type {body.frame_type}, '
                                     f'detail {body.detail})')
            if body.code == ErrorCode.BAD_CONFIG and body.frame_type == 0x2:
                field_ = ('scale1', 'scale2', 'watchdog_ms', 'sample_rate')[body.detail & 3]
                rate = int(round(self.rig.sample_rate))
                why = (f'sample rate {rate} Hz: the device takes '
                       f'{", ".join(map(str, SAMPLE_RATES))} Hz where its baud rate carries '
                       f'them ({SAMPLE_BITS} bit/s per Hz: up to 400 Hz at 115200); set a '
                       'lower rig.sample_rate or build the firmware for a faster link '
                       '(make -C firmware VSS_BAUD=1000000) and set the bridge baud to match'
                       if field_ == 'sample_rate' else f'{field_} out of the device range')
                self._to_fault(f'the device refused the CONFIG: {why}')
            if body.code == ErrorCode.VERSION:
                self._to_fault(str(VersionMismatch(PROTOCOL_VERSION, body.detail)).replace(
                    'the device speaks', 'the device was sent'))
        return None

    def _on_hello(self, h: Hello, now: float) -> None:
        if self.state is not State.HANDSHAKE:
            return
        if h.protocol_version != PROTOCOL_VERSION:
            self._to_fault(str(VersionMismatch(h.protocol_version)))
            return
        rig = self.rig
        problems = []
        if not math.isclose(h.q1_counts_per_m * rig.q1_resolution, 1.0, rel_tol=1e-4):
            problems.append(f'q1 {1.0 / h.q1_counts_per_m:.6g} m/count (rig file '
                            f'rig.q1_resolution {rig.q1_resolution:g})')
        if not math.isclose(h.q2_counts_per_rad * rig.q2_resolution, 1.0, rel_tol=1e-4):
            problems.append(f'q2 {1.0 / h.q2_counts_per_rad:.6g} rad/count (rig file '
                            f'rig.q2_resolution {rig.q2_resolution:g})')
        if h.r_bits != rig.output_encoder_bits:
            problems.append(f'output encoder {h.r_bits} bit (rig file '
                            f'rig.output_encoder_bits {rig.output_encoder_bits})')
        if problems:
            self._to_fault('the device is another rig than the rig file describes: '
                           + '; '.join(problems) + '. Pass the rig file of this rig '
                           '(rig_file parameter) or fix the firmware constants')
            return
        self.hello = h
        self.log('info', f'device {h.device_id:08X}, firmware {h.firmware_major}.'
                 f'{h.firmware_minor}.{h.firmware_patch}, protocol {h.protocol_version}')
        self._deadline = now + self.cfg.hello_timeout
        self._send_config(now)

    def _on_config_ack(self, ack: ConfigAck, now: float) -> None:
        want = (self.cfg.scale1, self.cfg.scale2, self.cfg.watchdog_ms,
                int(round(self.rig.sample_rate)))
        if tuple(ack) != want:
            self._to_fault(f'the device applied the configuration {tuple(ack)} instead of '
                           f'{want} (scale1, scale2, watchdog_ms, sample_rate)')
            return
        self._config_pending = False
        if self.state is State.HANDSHAKE:
            self.state = State.UNHOMED
            self._deadline = math.inf
            if self.cfg.auto_home:
                self._home(now)

    def _on_sample(self, s: Sample, now: float) -> Reading | None:
        self.stats.samples += 1
        if self.state in (State.DISCONNECTED, State.HANDSHAKE):
            return None
        stamp, dev = self.clock.stamp(s.time_us, now)
        self.stats.jitter.append(now - stamp)
        if self._last_dev is not None and dev - self._last_dev > 1.5 * self.rig.ts:
            # the device's clock jumped: sample periods without a sample here; those whose
            # frames were lost on the link (sequence gaps) are counted there, the rest the
            # device never sent (an overrun on the device)
            gap = round((dev - self._last_dev) / self.rig.ts) - 1
            self.stats.device_skipped += max(gap - self._lost_since_sample, 0)
        self._lost_since_sample = 0
        self._last_dev = dev
        self.last_sample = s
        steps = 1 << self.rig.output_encoder_bits
        raw = s.r_raw % steps
        self.last_r = (raw - steps if raw >= steps // 2 else raw) * self.rig.r_resolution
        if s.status & Status.SATURATED:
            self.stats.saturated += 1
        if s.last_command != self._last_cmd_seen:
            sent = self._pending.pop(s.last_command, None)
            if sent is not None:
                self.stats.latency.append(now - sent)
                # commands apply in order: the ones sent before it will not be seen now
                while self._pending and ((s.last_command - next(iter(self._pending)))
                                         & 0xFFFF) < 0x8000:
                    self._pending.pop(next(iter(self._pending)))
            self._last_cmd_seen = s.last_command
        # a trip is the WATCHDOG bit coming on, in whatever state this host is (stale,
        # UNHOMED after a lost link, homing); the first sample of a session may show one
        # latched before it
        latched = bool(s.status & Status.WATCHDOG)
        if latched and not self._watchdog_seen:
            self.stats.watchdog_trips += 1
        self._watchdog_seen = latched
        # while homing, a latched watchdog in samples sent before our ENABLE is old news
        if s.status & Status.WATCHDOG and (self.state is State.READY or (
                self.state is State.HOMING
                and (self._homing_seen or s.homing is Homing.HOMING))):
            self._enabled = False
            self.state = State.UNHOMED
            self._attempt = 0
            gap = self._host_gap_ms(now)
            if gap >= 0.5 * self.cfg.watchdog_ms:
                self.stats.host_stalls += 1
                cause = (f'this host sent no command for {gap:.0f} ms (the bridge process '
                         'stalled: give it a less loaded machine or a longer watchdog_ms)')
            else:
                cause = (f'this host sent a command at least every {gap:.0f} ms: they were '
                         'lost on the way (cable, port, or the device stalled)')
            self.log('error', 'device watchdog tripped (no valid command for '
                     f'{self.cfg.watchdog_ms} ms): motors stopped, UNHOMED; ' + cause
                     + ('; re-homing' if self.cfg.auto_home else ''))
            if self.cfg.auto_home:
                self._home(now)
            return None
        if self.state is State.HOMING:
            self._homing_progress(s, now)
            return None
        if self.state is State.READY:
            self.stats.published += 1
            return Reading(stamp, s.q1 * self.rig.q1_resolution, s.q2 * self.rig.q2_resolution,
                           self.last_r)
        return None

    def _homing_progress(self, s: Sample, now: float) -> None:
        h = s.homing
        if h is Homing.HOMING:
            self._homing_seen = True
            return
        if not self._homing_seen:
            return      # the device has not started this attempt yet
        if h is Homing.HOMED and abs(self.last_r) <= self.cfg.center_tolerance:
            self.state = State.READY
            self._deadline = math.inf
            self.log('info', f'READY: homed, output centred at {self.last_r:+.4f} rad '
                     f'(tolerance {self.cfg.center_tolerance:g})')
            return
        why = ('the device reports homing failed' if h is Homing.FAILED else
               f'output at {self.last_r:+.4f} rad after homing, tolerance '
               f'{self.cfg.center_tolerance:g} rad')
        if self._attempt < self.cfg.max_homing_attempts:
            self.log('warn', f'{why}; homing again')
            self._home(now)
        else:
            self._to_fault(f'FAULT: {why}, {self._attempt} homing attempts. Check that the '
                           'lever moves freely and the motor-2 index is clean, then call the '
                           "bridge's ~/home service")
            self._send(Enable(0), now)
            self._enabled = False

    # time ------------------------------------------------------------------------------
    def poll(self, now: float) -> None:
        """Timeouts: hello retries, homing timeout, stale commands, keep-alive, link."""
        st = self.state
        if st is State.DISCONNECTED:
            return
        if st is State.HANDSHAKE and now > self._deadline:
            if self._hello_tries >= self.cfg.hello_attempts:
                raise LinkFault(self._not_our_device())
            self._hello_tries += 1
            self._deadline = now + self.cfg.hello_timeout
            self._send(HelloRequest(PROTOCOL_VERSION), now)
            return
        if st is State.HOMING and not self._homing_seen and now - self._home_sent_at > 0.5:
            self._request_homing(now)        # ENABLE or HOME lost on the way: ask again
        if st is State.HOMING and now > self._deadline:
            self._to_fault(f'FAULT: homing did not finish within {self.cfg.homing_timeout:g} s')
            self._send(Enable(0), now)
            self._enabled = False
            return
        if (st in (State.UNHOMED, State.HOMING, State.READY) and not self.stale
                and now - self._last_rx > self.cfg.link_timeout):
            self.stale = True
            self.state = State.UNHOMED
            self._enabled = False
            self._user = None
            self.stats.last_error = f'no frame from the device for {self.cfg.link_timeout:g} s'
            self.log('error', f'link stale: {self.stats.last_error}; motion stopped, UNHOMED')
            return
        if self._enabled and st is not State.FAULT and not self._config_pending:
            user = self._user
            fresh = (st is State.READY and user is not None
                     and now - user[0] <= self.cfg.command_timeout)
            if now - self._sent_at >= self.cfg.keepalive:
                self._send(Command(user[1], user[2]) if fresh else Command(0, 0), now)

    def _host_gap_ms(self, now: float) -> float:
        """This host's longest gap [ms] between the commands it sent in the last second, or
        since the last one when it has not sent since (a stall). At a watchdog trip, half
        the watchdog or more is this host's own stall (it sends every ``keepalive`` at
        most; the link's delivery jitter made up the rest: a 73 ms gap here was 81 ms at
        the device); less, and the commands were lost on the way."""
        return max(max((g for t, g in self._gaps if now - t <= 1.0), default=0.0),
                   now - self._sent_at) * 1000.0

    def silent_for(self, now: float) -> float:
        return now - self._last_rx

    def command_stale(self, now: float) -> bool:
        return self._user is None or now - self._user[0] > self.cfg.command_timeout

    def _not_our_device(self) -> str:
        if self.bytes_in == 0:
            return ('the device did not answer the hello (no bytes in '
                    f'{self.cfg.hello_attempts * self.cfg.hello_timeout:g} s): is the firmware '
                    'of firmware/ flashed and the baud rate right?')
        if self.stats.frames or self.crc_errors >= max(2, self.stats.bad_frames / 2):
            return (f'the device answered with {self.bytes_in} bytes: {self.stats.frames} '
                    f'valid frames and {self.crc_errors} that failed their CRC '
                    f'({self.stats.bad_frames} bad in all), but no valid hello in '
                    f'{self.cfg.hello_attempts} tries: a vss_ros device behind a noisy line; '
                    'check the cable, its connectors and grounding, and the USB hub')
        return (f'the device answered with {self.bytes_in} bytes but no valid vss_ros hello '
                f'({self.stats.bad_frames} bad frames; first bytes {self.first_bytes[:24]!r}): '
                'this is not a vss_ros device or the baud rate is wrong; check the port and '
                'baud parameters')
