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
        device.wait(timeout=5)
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


def arguments() -> argparse.ArgumentParser:
    """The command line's options."""
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument('--duration', type=float, default=60.0)
    ap.add_argument('--rates', type=float, nargs='+', default=[200.0, 400.0])
    ap.add_argument('--no-graph', action='store_true', help='only the link alone')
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
    tabulate(arguments().parse_args())


if __name__ == '__main__':
    main()
