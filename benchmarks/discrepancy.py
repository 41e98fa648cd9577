"""Confusion matrix of ``vss analyze`` over hidden-effect cases (issue: >= 90 % named right,
no wrong name on clean data), parameter errors, and the wall time on 3 bags of 60 s.

Run: ``python benchmarks/discrepancy.py [--cases N] [--duration S]``. Each case draws a cause
(catalogue, none, or outside the catalogue), a magnitude of one to a few encoder steps, a
motion profile and a wall (``vss_ros_sim.hidden``), writes bags at Kvsa 200, 400, 800 and
runs the analysis on them exactly as ``vss analyze`` does.
"""
from __future__ import annotations

import argparse
from collections import Counter, defaultdict
import tempfile
import time

from vss_ros.analysis.workflow import analyze_bags
from vss_ros.rig import load_rig
from vss_ros_sim.hidden import CAUSES, draw, write_bags

OK_FOR = {'out_of_catalogue': ('unexplained', 'none')}


def run(rig, cases: int, duration: float, seed0: int, label: str, echo=print) -> list[tuple]:
    """Analyse ``cases`` hidden-effect cases on ``rig``; returns the cases' and the confusion
    matrix's tables [(columns, rows, notes)] (cells as printed), ``echo`` given each line."""
    confusion = defaultdict(Counter)
    perr = defaultdict(list)
    times = []
    right = 0
    named = []
    for i in range(cases):
        case = draw(seed0 + i, rig, cause=CAUSES[i % len(CAUSES)])
        with tempfile.TemporaryDirectory() as d:
            paths = write_bags(case, rig, d, duration)
            t0 = time.time()
            a, j, _ = analyze_bags(paths, rig)
            times.append(time.time() - t0)
        got = j['cause']
        confusion[case.cause][got] += 1
        ok = got in OK_FOR.get(case.cause, (case.cause,))
        right += ok
        if case.key and got == case.cause:
            perr[case.cause].append(abs(j['parameters'][case.key] - case.value) / case.value)
        named.append([label, f'{case.describe():60s}', f'{got:18s}', f'{j["confidence"]:.2f}',
                      f'{100 * j["gain"]["residual_rms_reduction"]:5.1f} %',
                      'ok' if ok else 'WRONG'])
        echo('  [{}] {} -> {} conf {} gain {} {}'.format(*named[-1]))
    names = [*CAUSES[:-1], 'unexplained']
    notes = [f'{label}: {right}/{cases} named right ({100 * right / cases:.0f} %); rows: truth, '
             'columns: named']
    echo('')
    echo(notes[0])
    columns = [f'{"":18s}', *(f'{n[:10]:>11s}' for n in names)]
    echo(''.join(columns))
    rows = []
    for truth in CAUSES:
        rows.append([f'{truth:18s}', *(f'{confusion[truth][n]:11d}' for n in names)])
        echo(''.join(rows[-1]))
    for cause, errs in perr.items():
        notes.append(f'  {cause:18s} parameter error: median '
                     f'{100 * sorted(errs)[len(errs) // 2]:.1f} %, max {100 * max(errs):.1f} % '
                     f'over {len(errs)}')
        echo(notes[-1])
    notes.append(f'  analysis wall time per case (3 bags of {duration:g} s): median '
                 f'{sorted(times)[len(times) // 2]:.1f} s, max {max(times):.1f} s')
    echo(notes[-1])
    return [(['rig', 'case', 'named', 'conf', 'gain', 'ok'], named, []),
            (columns, rows, notes)]


def arguments() -> argparse.ArgumentParser:
    """The command line's options."""
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument('--cases', type=int, default=40)
    ap.add_argument('--duration', type=float, default=60.0)
    ap.add_argument('--rig', default=None)
    ap.add_argument('--only', choices=('10', '14'), default=None)
    return ap


def tabulate(args: argparse.Namespace, echo=print) -> list[tuple]:
    """The tables of ``run`` for the 10-bit rig (the rig file's, or ``--rig``), then the
    14-bit one's; ``echo`` is given each printed line when ready."""
    from vss_ros.rig import config_path
    parts = []
    if args.only in (None, '10'):
        parts += run(load_rig(args.rig), args.cases, args.duration, 1000, '10 bit / 200 Hz',
                     echo)
    if args.only in (None, '14'):
        parts += run(load_rig(config_path('vsaut2_14bit.yaml')), args.cases, args.duration,
                     5000, '14 bit / 400 Hz', echo)
    return parts


def main() -> None:
    tabulate(arguments().parse_args(), lambda line: print(line, flush=True))

if __name__ == '__main__':
    main()
