"""The rig's Arduino, emulated: the link protocol in front of the plant simulation.

``DeviceCore`` is what the firmware does, sample by sample, with the plant of ``plant_sim``
behind it (same mechanics, encoder counts from the rig file): HELLO on request, CONFIG,
ENABLE, HOME, COMMAND; a SAMPLE frame every period once configured. It mirrors
``firmware/`` (the same rules; the protocol codec is the one of ``vss_ros.protocol``):

- Setpoints: ``int16 * scale`` in 32 bit, clamped to the drive limit (``max_rate``) with
  the SATURATED bit; applied only when enabled, not latched and homed.
- Watchdog: armed while enabled; no valid COMMAND for ``watchdog_ms`` -> motors stop,
  WATCHDOG latched, drives disabled, until ENABLE(1) (ENABLE(0) and HELLO_REQUEST keep it).
  A command is timed by its arrival in device time (integer microseconds; ``PtyDevice``
  maps the host clock onto its sample schedule) and the watchdog checked at every sample:
  the motors stop ``watchdog_ms`` to ``watchdog_ms`` + one period after the command
  (80-85 ms at the default 80 ms and 200 Hz), never earlier in real time.
- CONFIG: a sample rate the link's ``baud`` cannot carry is refused (BAD_CONFIG, field 3).
  A new rate takes effect at the next sample; the device time runs on continuously.
- CONFIG and power-on values: the limits of ``vss_ros.link_limits``, as the firmware's.
- Homing: q1 to its reference switch (count ``q1_home``), q2 to its index pulse, which
  comes once per motor revolution (2000 counts = 0.095 rad at the joint); latching the wrong
  pulse (probability ``off_centre``, seeded, or the first ``off_centre_homings`` homings)
  leaves the output one revolution off-centre, as the absolute output encoder then shows.

``PtyDevice`` runs a core in real time on a pseudo-terminal (``vss device``).
"""
from __future__ import annotations

from dataclasses import dataclass
import math
import os
from pathlib import Path
import select
import subprocess
import sys
import threading
import time
import tty

import numpy as np

from vss_ros.controller import q1_reference
from vss_ros.effects import Effects
from vss_ros.link_limits import (
    bad_config_field,
    BAUD_DEFAULT,
    SCALE_POWER_ON,
    WATCHDOG_MS_DEFAULT,
)
from vss_ros.protocol import (
    Command,
    Config,
    ConfigAck,
    device_setpoint,
    Enable,
    encode,
    Error,
    ErrorCode,
    frame_type,
    FrameDecoder,
    Hello,
    HelloRequest,
    Home,
    Homing,
    PROTOCOL_VERSION,
    ProtocolError,
    Sample,
    Status,
    UnknownType,
    VersionMismatch,
)
from vss_ros.rig import Rig
from vss_ros_sim.plant import Plant, S_Q1, S_Q2, S_R, S_RD, S_V1, S_V2, Wall

FIRMWARE = (1, 0, 0)
COUNTS_PER_REV = 2000


@dataclass(frozen=True)
class DeviceOptions:
    device_id: int = 0x56534101
    max_rate1: int = 10_000          # [counts/s] drive limit, motor 1 (0.1 m/s)
    max_rate2: int = 420_000         # [counts/s] drive limit, motor 2 (20 rad/s)
    drive_delay: float = 0.003       # [s] from a command's arrival to the drive acting on it
    off_centre: float = 0.0          # probability that a homing latches the wrong index
    off_centre_homings: int = 0      # the first N homings end off-centre
    homing_speed: float = 0.5        # [rad/s] of q2 while homing
    baud: int = BAUD_DEFAULT         # [bit/s] the host link's (the rates it carries)
    seed: int = 0


class DeviceCore:
    """One emulated device; feed it received bytes, call ``tick()`` once per period."""

    def __init__(self, rig: Rig, wall: Wall | None = None, effects: Effects | None = None,
                 options: DeviceOptions | None = None) -> None:
        self.rig = rig
        self.opt = options or DeviceOptions()
        self.rng = np.random.default_rng(self.opt.seed)
        self.plant = Plant(rig, wall=wall, effects=effects, q1=q1_reference(rig, 400.0))
        self.q1_home = int(round(q1_reference(rig, 400.0) / rig.q1_resolution))
        # power-on: the incremental counters start anywhere
        self.ref1 = int(self.rng.integers(-5000, 5000))
        self.ref2 = int(self.rng.integers(-5000, 5000))
        self.decoder = FrameDecoder()
        self.out = bytearray()
        self.seq = 0
        self.rate = int(round(rig.sample_rate))
        self.scale = (SCALE_POWER_ON, SCALE_POWER_ON)
        self.watchdog_ms = WATCHDOG_MS_DEFAULT
        self.streaming = False
        self.enabled = False
        self.latched = False
        self.homing = Homing.UNHOMED
        self.homings = 0
        self.time_us = 0
        self.last_valid_us = 0             # device time of the last valid command [us]
        self._arrival_us = 0
        self.tripped_at = math.nan
        self.last_seq = 0
        self.setpoint = (0, 0)             # counts/s
        self.pending: list[tuple[float, tuple[int, int]]] = []
        self.saturated = False
        self.bad_frames = 0
        self._home_target: tuple[float, float] | None = None
        self._home_start = 0.0

    @property
    def now(self) -> float:
        return self.time_us * 1e-6

    @property
    def last_valid(self) -> float:
        """Device time [s] of the last valid command (or ENABLE(1))."""
        return self.last_valid_us * 1e-6

    # frames in -------------------------------------------------------------------------
    def _send(self, body) -> None:
        self.out += encode(body, self.seq)
        self.seq = (self.seq + 1) & 0xFFFF

    def receive(self, data: bytes, at_us: int | None = None) -> None:
        """Bytes from the host that arrived at device time ``at_us`` [us] (default: the next
        sample's instant); a valid command feeds the watchdog from there."""
        # never after the next sample's instant: that sample echoes what arrives now
        self._arrival_us = self.time_us if at_us is None else min(at_us, self.time_us)
        for item in self.decoder.feed(data):
            if isinstance(item, VersionMismatch):
                self._send(Error(ErrorCode.VERSION, item.frame_type, PROTOCOL_VERSION))
            elif isinstance(item, UnknownType):
                self._send(Error(ErrorCode.UNKNOWN_TYPE, item.frame_type, 0))
            elif isinstance(item, ProtocolError):
                self.bad_frames += 1
                self._send(Error(ErrorCode.BAD_FRAME, 0, self.bad_frames & 0xFFFF))
            else:
                self._frame(item.seq, item.body)

    def _frame(self, seq: int, body) -> None:
        if isinstance(body, HelloRequest):
            # a fresh session: homing in progress is abandoned, HOMED and the latch stay
            self.streaming = False
            self.enabled = False
            self._stop()
            self._send(Hello(PROTOCOL_VERSION, *FIRMWARE, self.opt.device_id,
                             1.0 / self.rig.q1_resolution, 1.0 / self.rig.q2_resolution,
                             self.rig.output_encoder_bits, self.rate, self.opt.max_rate1,
                             self.opt.max_rate2, self.q1_home))
        elif isinstance(body, Config):
            bad = bad_config_field(*body, baud=self.opt.baud)
            if bad is not None:
                self._send(Error(ErrorCode.BAD_CONFIG, 2, bad))
                return
            self.scale = (body.scale1, body.scale2)
            self.watchdog_ms = body.watchdog_ms
            if body.sample_rate != self.rate:
                self._set_rate(body.sample_rate)
            self.streaming = True
            self._send(ConfigAck(*body))
        elif isinstance(body, Enable):
            self.enabled = bool(body.enable)
            if self.enabled:                # only ENABLE(1) clears a latched watchdog
                self.latched = False
                self.last_valid_us = self._arrival_us
            else:
                self._stop()
        elif isinstance(body, Home):
            if not self.enabled:
                self._send(Error(ErrorCode.NOT_READY, 4, 1 if self.latched else 0))
                return
            self._start_homing()
        elif isinstance(body, Command):
            if not self.enabled:
                self._send(Error(ErrorCode.NOT_READY, 5, 1 if self.latched else 0))
                return
            self.last_valid_us = self._arrival_us
            self.last_seq = seq
            if self.homing is not Homing.HOMED:
                return      # a keep-alive; homing drives the motors itself
            v1, s1 = device_setpoint(body.u1, self.scale[0], self.opt.max_rate1)
            v2, s2 = device_setpoint(body.u2, self.scale[1], self.opt.max_rate2)
            self.saturated |= s1 or s2
            self.pending.append((self.now + self.opt.drive_delay, (v1, v2)))
        else:                               # a device-to-host frame
            self._send(Error(ErrorCode.UNKNOWN_TYPE, frame_type(body), 0))

    def _set_rate(self, rate: int) -> None:
        """A new sample period: the plant keeps its state, its step follows the period."""
        old = self.plant
        self.plant = Plant(self.rig.replace(sample_rate=float(rate)), wall=old.wall,
                           effects=old.effects)
        self.plant.s[:] = old.s
        self.rate = rate

    def _stop(self) -> None:
        self.setpoint = (0, 0)
        self.pending.clear()
        if self.homing is Homing.HOMING:
            self.homing = Homing.UNHOMED

    # homing ----------------------------------------------------------------------------
    def _start_homing(self) -> None:
        self.homings += 1
        rev = COUNTS_PER_REV * self.rig.q2_resolution
        wrong = (self.homings <= self.opt.off_centre_homings
                 or self.rng.random() < self.opt.off_centre)
        offset = rev * (1 if self.rng.random() < 0.5 else -1) if wrong else 0.0
        self._home_target = (self.q1_home * self.rig.q1_resolution, offset)
        self._home_start = self.now
        self.homing = Homing.HOMING
        self.pending.clear()

    def _homing_setpoint(self) -> np.ndarray:
        """The device's own position loop while homing [m/s, rad/s]; finishes homing."""
        s = self.plant.s
        q1t, q2t = self._home_target
        e1, e2 = q1t - s[S_Q1], q2t - s[S_Q2]
        u = np.array([np.clip(20.0 * e1, -0.01, 0.01),
                      np.clip(20.0 * e2, -self.opt.homing_speed, self.opt.homing_speed)])
        settled = (abs(e1) < 2 * self.rig.q1_resolution and abs(e2) < 2 * self.rig.q2_resolution
                   and abs(s[S_RD]) < 0.01 and abs(s[S_R] - s[S_Q2]) < 0.01)
        if settled and self.now - self._home_start > 0.2:
            # the counters are referenced here: q1 to its switch, q2 to the index it latched
            self.ref1 = int(round(s[S_Q1] / self.rig.q1_resolution)) - self.q1_home
            self.ref2 = int(round(s[S_Q2] / self.rig.q2_resolution))
            s[S_V1] = s[S_V2] = 0.0
            self.homing = Homing.HOMED
            return np.zeros(2)
        if self.now - self._home_start > 8.0:
            self.homing = Homing.FAILED
            return np.zeros(2)
        return u

    # time ------------------------------------------------------------------------------
    def tick(self) -> bytes:
        """One sample period: watchdog, sample, plant step. Returns the bytes to send."""
        ts = 1.0 / self.rate
        if self.enabled and self.time_us - self.last_valid_us >= self.watchdog_ms * 1000:
            self.enabled = False
            self.latched = True
            self.tripped_at = self.now
            self._stop()
        y = self.plant.measure()
        if self.streaming:
            steps = 1 << self.rig.output_encoder_bits
            status = (int(self.homing) | (Status.WATCHDOG if self.latched else 0)
                      | (Status.SATURATED if self.saturated else 0)
                      | (Status.ENABLED if self.enabled else 0))
            self._send(Sample(self.time_us & 0xFFFFFFFF,
                              int(round(y[1] / self.rig.q1_resolution)) - self.ref1,
                              int(round(y[2] / self.rig.q2_resolution)) - self.ref2,
                              int(round(y[0] / self.rig.r_resolution)) % steps,
                              int(status), self.last_seq))
            self.saturated = False
        sub = self.plant.sub
        dt = ts / sub
        cmds = np.zeros((sub, 2))
        res = np.array([self.rig.q1_resolution, self.rig.q2_resolution])
        for j in range(sub):
            t = self.now + j * dt
            while self.pending and self.pending[0][0] <= t:
                self.setpoint = self.pending.pop(0)[1]
            if self.homing is Homing.HOMING and self.enabled:
                cmds[j] = self._homing_setpoint() if j == 0 else cmds[0]
            elif self.enabled and self.homing is Homing.HOMED:
                cmds[j] = np.array(self.setpoint) * res
        self.plant.advance(cmds)
        self.time_us += int(round(1e6 / self.rate))
        out = bytes(self.out)
        self.out.clear()
        return out


def open_pty(link: str | Path | None = None) -> tuple[int, int, str, Path | None]:
    """A raw pseudo-terminal: (master fd, non-blocking; slave fd; slave path; link).

    ``link``, if given, is (re)made a symlink to the slave, atomically.
    """
    master, slave = os.openpty()
    tty.setraw(slave)
    os.set_blocking(master, False)
    port = os.ttyname(slave)
    if link is None:
        return master, slave, port, None
    link = Path(link)
    tmp = link.with_name(link.name + '.tmp')
    tmp.unlink(missing_ok=True)
    tmp.symlink_to(port)
    tmp.replace(link)
    return master, slave, port, link


class PtyDevice:
    """A ``DeviceCore`` on a pseudo-terminal, stepped in real time by a thread.

    ``link`` (optional) is a symlink to the pty's slave that is (re)made at start, so a
    bridge can be pointed at one path across emulator restarts.
    """

    def __init__(self, core: DeviceCore, link: str | Path | None = None) -> None:
        self.core = core
        self.master, self.slave, self.port, self.link = open_pty(link)
        self._stop = threading.Event()
        self._held: list[tuple[int, bytes]] = []    # (arrival [us], bytes) for a later sample
        self.thread = threading.Thread(target=self._run, name='vss-device', daemon=True)

    @property
    def path(self) -> str:
        return str(self.link) if self.link is not None else self.port

    def start(self) -> PtyDevice:
        self.thread.start()
        return self

    def _run(self) -> None:
        # the schedule is the device's own clock: the next sample (device time t_k) is due
        # at epoch + (t_k - t0), so a new rate takes effect with the period that follows the
        # sample it first applies to, with nothing to restart
        epoch, t0 = time.monotonic(), self.core.time_us
        while not self._stop.is_set():
            t_k = self.core.time_us
            due = epoch + (t_k - t0) * 1e-6
            # bytes are timed by their arrival in device time (sample k is at t_k, due at
            # due); those read before sample k are echoed by it, the rest by the next one
            while (wait := due - time.monotonic()) > 0.0:
                r, _, _ = select.select([self.master], [], [], wait)
                if r:
                    self._receive(t_k + int((time.monotonic() - due) * 1e6))
            if time.monotonic() - due > 1.0:      # suspended: resynchronise (lose samples)
                epoch, t0 = time.monotonic(), t_k
                due = epoch
            while self._held and self._held[0][0] <= self.core.time_us:
                self.core.receive(*reversed(self._held.pop(0)))
            out = self.core.tick()
            if out:
                try:
                    os.write(self.master, out)
                except BlockingIOError:
                    pass                          # nobody reads the port: the UART drops
                except OSError:
                    pass
            r, _, _ = select.select([self.master], [], [], 0.0)   # running late, too
            if r:
                self._receive(t_k + int((time.monotonic() - due) * 1e6))

    def _receive(self, at_us: int) -> None:
        """Read the port; bytes that arrived after the next sample's instant (this emulator
        running late) are held for the sample after it, so their echo and their watchdog
        time agree and the motors never stop early in real time."""
        try:
            data = os.read(self.master, 4096)
        except OSError:
            return
        if not data:
            return
        # held for one sample at most (a running-late emulator catches up by one period)
        at_us = min(at_us, self.core.time_us + int(round(1e6 / self.core.rate)))
        if at_us <= self.core.time_us and not self._held:
            self.core.receive(data, at_us)
        else:
            self._held.append((at_us, data))

    def close(self) -> None:
        self._stop.set()
        if self.thread.is_alive():
            self.thread.join(timeout=2.0)
        for fd in (self.master, self.slave):
            try:
                os.close(fd)
            except OSError:
                pass
        if self.link is not None and self.link.is_symlink():
            try:
                if os.readlink(self.link) == self.port:
                    self.link.unlink()
            except OSError:
                pass


class ForeignDevice(PtyDevice):
    """Not a vss_ros device: streams NMEA-like text lines (tests the bridge's refusal)."""

    def __init__(self, link: str | Path | None = None) -> None:
        super().__init__(None, link)

    def _run(self) -> None:
        k = 0
        while not self._stop.wait(0.05):
            line = f'$GPGGA,{k:06d},5213.0,N,00651.0,E,1,08,0.9,12.0,M,,*47\r\n'.encode()
            try:
                os.read(self.master, 4096)
            except OSError:
                pass
            try:
                os.write(self.master, line)
            except OSError:
                pass
            k += 1


def spawn(rig_file: str | Path, link: str | Path, *args: str) -> subprocess.Popen:
    """``vss device --rig RIG --link LINK ARGS`` in a process of its own, once its port is up.

    Raises RuntimeError with what it printed if the port did not appear.
    """
    proc = subprocess.Popen([sys.executable, '-m', 'vss_ros.apps.cli', 'device', '--rig',
                             str(rig_file), '--link', str(link), *args],
                            stdout=subprocess.PIPE, text=True)
    line = proc.stdout.readline()
    if not Path(link).is_symlink():
        proc.kill()
        raise RuntimeError(f'the device emulator did not start: {line!r}')
    return proc
