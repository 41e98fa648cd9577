"""Serial link performance: frames, losses, latency, jitter, CPU; then the graph over it.

Run: ``python benchmarks/link.py [--duration 60] [--rates 200 400]``.

1. The link alone: the device emulator (``vss device``, its own process) on a pty and, in
   this process, the bridge's ``LinkSession`` over pyserial with the bridge's read loop,
   sending one command per sample (a sine). Frames per second received and lost, latency
   from a command to the first sample that carries its sequence number, the stamp jitter
   (arrival - stamp), CPU of both sides. A pty carries bytes as fast as they are written:
   the baud rate is not emulated, so the bytes per frame give the baud each rate needs.
2. The graph over the link (``graph_latency.run`` with ``source='emulator'``): bridge,
   controller, svf, estimator each in its own process for ``--duration`` s per rate.
3. ``--watchdog N``: on the emulator and the firmware in simavr, N watchdog trips at 80 and
   200 ms (200 Hz): the tripping sample's device time after the sample echoing the last
   command, and host time from sending that command to the tripping sample's arrival
   (min / max); and the rate that arrives at 1 kHz over a 1000000 baud link.
"""
from __future__ import annotations

import argparse
import math
import os
from pathlib import Path
import resource
import sys
import tempfile
import time

import numpy as np
import serial

sys.path.insert(0, str(Path(__file__).resolve().parent))
from graph_latency import cpu_seconds, start_emulator, write_rig  # noqa: E402
from graph_latency import run as run_graph

from vss_ros.link import LinkSession, State  # noqa: E402
from vss_ros.protocol import Command, frame_size, Sample  # noqa: E402
from vss_ros.rig import load_rig  # noqa: E402


def connect(rig, ser: serial.Serial, timeout: float) -> LinkSession:
    """A ``LinkSession`` over ``ser`` driven as the bridge's reader does, until READY."""
    session = LinkSession(rig, ser)
    session.start(time.time())
    end = time.monotonic() + timeout
    while session.state is not State.READY and time.monotonic() < end:
        session.receive(ser.read(max(1, ser.in_waiting)), time.time())
        session.poll(time.time())
    if session.state is not State.READY:
        raise RuntimeError(f'the device did not get READY: {session.state} {session.fault} '
                           f'{session.stats}')
    return session


def link_only(rate: float, duration: float) -> list[str]:
    """The link alone at ``rate`` [Hz] for ``duration`` [s]: prints its two lines, returns
    its row of ``LINK_COLUMNS``."""
    tmp = Path(tempfile.mkdtemp())
    rig_file = write_rig(rate, tmp)
    rig = load_rig(rig_file)
    device, link = start_emulator(rig_file, tmp)
    ser = serial.Serial(str(link), 115200, timeout=0.002, exclusive=True)
    try:
        session = connect(rig, ser, 15.0)
        s0 = session.stats.samples
        lost0 = session.stats.lost
        cpu0 = resource.getrusage(resource.RUSAGE_SELF)
        dcpu0 = cpu_seconds(device.pid)
        t0 = time.monotonic()
        session.stats.latency.clear()
        session.stats.jitter.clear()
        lat, jit = [], []
        while time.monotonic() - t0 < duration:
            data = ser.read(max(1, ser.in_waiting))
            now = time.time()
            readings = session.receive(data, now) if data else []
            session.poll(now)
            for r in readings:
                session.command(0.0, 0.3 * math.cos(2 * math.pi * 0.5 * r.t), now)
            if len(session.stats.latency) > 1000:
                lat += list(session.stats.latency)
                jit += list(session.stats.jitter)
                session.stats.latency.clear()
                session.stats.jitter.clear()
        wall = time.monotonic() - t0
        cpu1 = resource.getrusage(resource.RUSAGE_SELF)
        dcpu = cpu_seconds(device.pid) - dcpu0
        lat = np.array(lat + list(session.stats.latency))
        jit = np.array(jit + list(session.stats.jitter))
    finally:
        ser.close()
        device.terminate()
        device.wait(timeout=30)        # a loaded host: its exit takes seconds
    got = session.stats.samples - s0
    lost = session.stats.lost - lost0
    host = (cpu1.ru_utime + cpu1.ru_stime - cpu0.ru_utime - cpu0.ru_stime) / wall
    sample_b = frame_size(Sample(0, 0, 0, 0, 0, 0))
    cmd_b = frame_size(Command(0, 0))
    print(f'{rate:6.0f} Hz link for {wall:.0f} s: {got / wall:.1f} frames/s received, '
          f'{lost} lost, {session.stats.bad_frames} bad; sample frame {sample_b} B, command '
          f'{cmd_b} B -> needs {10 * sample_b * rate:.0f} bit/s down, '
          f'{10 * cmd_b * rate:.0f} up (8N1)')
    print(f'        latency command -> sample that reflects it: p50 '
          f'{1e3 * np.percentile(lat, 50):.2f} ms, p99 {1e3 * np.percentile(lat, 99):.2f} ms; '
          f'stamp jitter p50 {1e3 * np.percentile(jit, 50):.3f} ms, p99 '
          f'{1e3 * np.percentile(jit, 99):.3f} ms; CPU bridge loop {100 * host:.0f} %, '
          f'emulator {100 * dcpu / wall:.0f} %')
    return [f'{rate:.0f} Hz', f'{wall:.0f} s', f'{got / wall:.1f}', f'{lost}',
            f'{session.stats.bad_frames}', f'{sample_b} B', f'{cmd_b} B',
            f'{10 * sample_b * rate:.0f}', f'{10 * cmd_b * rate:.0f}',
            f'{1e3 * np.percentile(lat, 50):.2f} ms', f'{1e3 * np.percentile(lat, 99):.2f} ms',
            f'{1e3 * np.percentile(jit, 50):.3f} ms', f'{1e3 * np.percentile(jit, 99):.3f} ms',
            f'{100 * host:.0f} %', f'{100 * dcpu / wall:.0f} %']


# the columns of link_only's rows
LINK_COLUMNS = ['rate', 'for', 'frames/s received', 'lost', 'bad', 'sample frame',
                'command frame', 'needs bit/s down (8N1)', 'up', 'latency command -> sample p50',
                'p99', 'stamp jitter p50', 'p99', 'CPU bridge loop', 'emulator']


def _device(kind: str, tmp: Path, baud: int = 115200):
    """The emulator or the firmware in simavr on a pty: (process, pyserial port)."""
    import subprocess
    link = tmp / f'{kind}-{baud}'
    root = Path(__file__).resolve().parent.parent
    if kind == 'emulator':
        cmd = [sys.executable, '-m', 'vss_ros.apps.cli', 'device', '--link', str(link),
               '--baud', str(baud)]
    else:
        elf = root / ('firmware/build-mega2560' + ('' if baud == 115200 else f'-{baud}')
                      + '/firmware.elf')
        cmd = [str(root / 'firmware/sim/vss_sim'), str(elf), '--link', str(link)]
    proc = subprocess.Popen(cmd, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    end = time.monotonic() + 60.0
    while not link.is_symlink() and time.monotonic() < end:
        time.sleep(0.05)
    return proc, serial.Serial(str(link), baud, timeout=0.002)


class _Wire:
    """Frames to and from a device with their host times (vss_ros.protocol's codec)."""

    def __init__(self, ser: serial.Serial) -> None:
        from vss_ros.protocol import FrameDecoder
        self.ser, self.dec, self.seq = ser, FrameDecoder(), 0

    def send(self, body) -> tuple[int, float]:
        from vss_ros.protocol import encode
        seq, self.seq = self.seq, (self.seq + 1) & 0xFFFF
        self.ser.write(encode(body, seq))
        return seq, time.monotonic()

    def until(self, cond, timeout: float = 2.0):
        end = time.monotonic() + timeout
        while time.monotonic() < end:
            data = self.ser.read(max(1, self.ser.in_waiting))
            now = time.monotonic()
            for p in self.dec.feed(data):
                if hasattr(p, 'body') and cond(p.body):
                    return p.body, now
        raise RuntimeError('the device did not answer as expected')


def _configured(ser, watchdog_ms: int, rate: int) -> _Wire:
    """A wire to a device that has answered HELLO (it may still be starting: up to 60 s) and
    acknowledged its configuration (``watchdog_ms`` [ms], ``rate`` [Hz])."""
    from vss_ros.protocol import Config, ConfigAck, Hello, HelloRequest
    w = _Wire(ser)
    for _ in range(120):
        w.send(HelloRequest())
        try:
            w.until(lambda b: isinstance(b, Hello), 0.5)
            break
        except RuntimeError:
            continue
    w.send(Config(1, 16, watchdog_ms, rate))
    w.until(lambda b: isinstance(b, ConfigAck))
    return w


def watchdog_trips(kind: str, watchdog_ms: int, n: int, rate: int = 200) -> tuple:
    """n trips: (device ms from the echo, host ms from the last command), each (min, max)."""
    from vss_ros.protocol import Command, Enable, Status
    tmp = Path(tempfile.mkdtemp())
    proc, ser = _device(kind, tmp)
    try:
        w = _configured(ser, watchdog_ms, rate)
        dev, host = [], []
        for _ in range(n):
            w.send(Enable(1))
            end = time.monotonic() + 0.25
            while time.monotonic() < end:
                seq, sent = w.send(Command(0, 0))
                time.sleep(0.01)
            echo, _ = w.until(lambda b: isinstance(b, Sample) and b.last_command == seq)
            trip, at = w.until(lambda b: isinstance(b, Sample) and b.status & Status.WATCHDOG)
            dev.append(((trip.time_us - echo.time_us) & 0xFFFFFFFF) / 1000.0)
            host.append((at - sent) * 1000.0)
        return (min(dev), max(dev)), (min(host), max(host))
    finally:
        ser.close()
        proc.terminate()
        proc.wait(timeout=10)


def delivered_rate(kind: str, rate: int, baud: int, seconds: float = 5.0) -> tuple:
    """(samples/s by arrival, by device time, lost by sequence) at ``rate`` over ``baud``."""
    tmp = Path(tempfile.mkdtemp())
    proc, ser = _device(kind, tmp, baud)
    try:
        w = _configured(ser, 80, rate)
        got = []
        end = time.monotonic() + seconds
        while time.monotonic() < end:
            data = ser.read(max(1, ser.in_waiting))
            now = time.monotonic()
            got += [(p.body.time_us, now) for p in w.dec.feed(data)
                    if hasattr(p, 'body') and isinstance(p.body, Sample)]
        span_dev = ((got[-1][0] - got[0][0]) & 0xFFFFFFFF) * 1e-6
        return ((len(got) - 1) / (got[-1][1] - got[0][1]), (len(got) - 1) / span_dev,
                round(span_dev * rate) + 1 - len(got))
    finally:
        ser.close()
        proc.terminate()
        proc.wait(timeout=10)


def watchdog_report(n: int) -> None:
    for kind in ('emulator', 'firmware'):
        for wd in (80, 200):
            (d0, d1), (h0, h1) = watchdog_trips(kind, wd, n)
            print(f'watchdog {wd} ms at 200 Hz, {kind}, {n} trips: device time from the sample '
                  f'echoing the last command {d0:.1f} .. {d1:.1f} ms; host time from sending '
                  f'it to the tripping sample {h0:.1f} .. {h1:.1f} ms', flush=True)
        arrival, device, lost = delivered_rate(kind, 1000, 1_000_000)
        print(f'1 kHz at 1000000 baud, {kind}: {device:.1f} samples/s by device time, '
              f'{arrival:.1f} arriving per host second, {lost} lost', flush=True)


def arguments() -> argparse.ArgumentParser:
    """The command line's options."""
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument('--duration', type=float, default=60.0)
    ap.add_argument('--rates', type=float, nargs='+', default=[200.0, 400.0])
    ap.add_argument('--no-graph', action='store_true', help='only the link alone')
    ap.add_argument('--watchdog', type=int, default=0, metavar='N',
                    help='only the watchdog timing (N trips) and 1 kHz at 1000000 baud, on '
                    'the emulator and the firmware (built by scripts/firmware.sh and '
                    '`make -C firmware VSS_BAUD=1000000`)')
    return ap


def tabulate(args: argparse.Namespace, echo=print) -> list[tuple]:
    """The link alone's table and the graph's over it: [(columns, rows, notes)], the graph's
    notes each run's lines. ``link_only`` prints its lines itself; ``echo`` is given the
    graph's."""
    from graph_latency import table

    from vss_ros.apps.graph import localhost_env
    os.environ.update(localhost_env(dict(os.environ)))
    parts = [(LINK_COLUMNS, [link_only(rate, min(args.duration, 20.0)) for rate in args.rates],
              [])]
    if not args.no_graph:
        notes = []

        def keep(line: str) -> None:
            notes.append(line.strip())
            echo(line)
        rows = [run_graph(rate, args.duration, source='emulator', echo=keep)
                for rate in args.rates]
        parts.append((*table(rows, 'emulator', lambda line: None), notes))
    return parts


def main() -> None:
    args = arguments().parse_args()
    if args.watchdog:
        watchdog_report(args.watchdog)
        return
    tabulate(args)


if __name__ == '__main__':
    main()
