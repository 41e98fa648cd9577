"""The firmware on the emulated AVR: cycles per sample, headroom, UART throughput, memory.

Run: ``python benchmarks/firmware.py [--duration 10]``. Builds the firmware (115200 and
1000000 baud) and the simavr harness (scripts/firmware.sh), then for each baud and sample
rate runs the ELF in simavr at 16 MHz, real time, with the bridge's ``LinkSession`` over
the pty sending one command per sample, and prints what the harness measured (cycles in
the sampling interrupt and in the sample's processing, from the firmware's timing pins) and
what the host received.
"""
from __future__ import annotations

import argparse
import math
from pathlib import Path
import re
import signal
import subprocess
import sys
import tempfile
import time

import serial

sys.path.insert(0, str(Path(__file__).resolve().parent))
from graph_latency import write_rig  # noqa: E402
from link import connect  # noqa: E402

from vss_ros.link_limits import sample_rate_carried  # noqa: E402
from vss_ros.rig import load_rig  # noqa: E402

ROOT = Path(__file__).resolve().parent.parent


def run(elf: Path, rate: float, duration: float) -> tuple[str, float, tuple[int, int]]:
    tmp = Path(tempfile.mkdtemp())
    rig = load_rig(write_rig(rate, tmp))
    link = tmp / 'device'
    log = tmp / 'sim.log'
    proc = subprocess.Popen([str(ROOT / 'firmware/sim/vss_sim'), str(elf), '--link', str(link)],
                            stdout=subprocess.DEVNULL, stderr=open(log, 'w'))
    try:
        end = time.monotonic() + 10
        while not link.is_symlink() and time.monotonic() < end:
            time.sleep(0.02)
        ser = serial.Serial(str(link), 115200, timeout=0.002)
        s = connect(rig, ser, 20.0)
        n0, lost0, skip0 = s.stats.samples, s.stats.lost, s.stats.device_skipped
        t0 = time.monotonic()
        while time.monotonic() - t0 < duration:
            d = ser.read(max(1, ser.in_waiting))
            now = time.time()
            for r in (s.receive(d, now) if d else []):
                s.command(0.0, 0.3 * math.cos(math.pi * r.t), now)
            s.poll(now)
        wall = time.monotonic() - t0
        got, lost = s.stats.samples - n0, s.stats.lost - lost0
        skipped = s.stats.device_skipped - skip0
        ser.close()
    finally:
        proc.send_signal(signal.SIGINT)
        proc.wait(timeout=10)
    stats = [ln for ln in log.read_text().splitlines() if 'per sample' in ln]
    return (stats[-1] if stats else log.read_text()[-300:]), got / wall, (lost, skipped)


def arguments() -> argparse.ArgumentParser:
    """The command line's options."""
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument('--duration', type=float, default=10.0)
    return ap


def tabulate(args: argparse.Namespace, echo=print) -> list[tuple]:
    """The table: [(columns, rows, notes)], a row per baud and rate, the notes the memory
    line (and the runs without timing); ``echo`` is given each printed line when ready."""
    out = subprocess.run(['bash', 'scripts/firmware.sh'], cwd=ROOT, capture_output=True,
                         text=True, check=True).stdout
    subprocess.run(['make', '-s', '-C', 'firmware', 'VSS_BAUD=1000000'], cwd=ROOT, check=True,
                   capture_output=True)
    notes = [re.search(r'flash .*', out).group(0) + ' (the Mega 2560: 256 KiB flash, 8 KiB RAM)']
    echo(notes[0])
    rows = []
    for baud, elf in ((115200, 'firmware/build-mega2560/firmware.elf'),
                      (1000000, 'firmware/build-mega2560-1000000/firmware.elf')):
        for rate in (200.0, 1000.0):
            if not sample_rate_carried(int(rate), baud):
                notes.append(f'{baud} baud {rate:.0f} Hz: refused by the device (BAD_CONFIG '
                             'sample_rate): the baud rate cannot carry the samples')
                echo(notes[-1])
                continue
            line, fps, lost = run(ROOT / elf, rate, args.duration)
            m = re.search(r'per sample (\d+) cycles \(max (\d+)\) processing \+ (\d+) \(max '
                          r'(\d+)\) in the sampling interrupt = ([\d.]+) us.*: ([\d.]+) % busy',
                          line)
            if not m:
                notes.append(f'{baud} baud {rate:.0f} Hz: no timing from the harness: {line}')
                echo(notes[-1])
                continue
            proc_c, proc_max, isr_c, isr_max, us, busy = m.groups()
            sim, wall = map(float, re.search(r'simulated ([\d.]+) s in ([\d.]+) s wall',
                                             line).groups())
            rows.append([f'{baud}', f'{rate:.0f} Hz', f'{fps:.1f}', f'{100 * fps / rate:.0f} %',
                         f'{lost[0]}', f'{lost[1]}', f'{proc_c} (max {proc_max})',
                         f'{isr_c} (max {isr_max})', f'{us} us', f'{busy} %',
                         f'{100 - float(busy):.0f} %', f'{100 * sim / wall:.0f} %'])
            echo(f'{baud:7d} baud, {rate:5.0f} Hz: {fps:6.1f} samples/s received '
                 f'({100 * fps / rate:.0f} %), {lost[0]} lost on the link, {lost[1]} periods '
                 f'skipped by the device; per sample {proc_c} cycles '
                 f'processing (max {proc_max}) + {isr_c} in the interrupt (max {isr_max}) = '
                 f'{us} us; {busy} % of the period busy, headroom {100 - float(busy):.0f} %; '
                 f'simavr ran at {100 * sim / wall:.0f} % of real time')
    columns = ['baud', 'rate', 'samples/s received', 'received', 'lost on the link',
               'periods skipped by the device', 'cycles processing', 'cycles in the interrupt',
               'per sample', 'period busy', 'headroom', 'simavr speed (of real time)']
    return [(columns, rows, notes)]


def main() -> None:
    tabulate(arguments().parse_args())


if __name__ == '__main__':
    main()
