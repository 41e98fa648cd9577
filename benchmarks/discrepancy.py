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


def run(rig, cases: int, duration: float, seed0: int, label: str) -> None:
    confusion = defaultdict(Counter)
    perr = defaultdict(list)
    times = []
    right = 0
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
        print(f'  [{label}] {case.describe():60s} -> {got:18s} conf {j["confidence"]:.2f} '
              f'gain {100 * j["gain"]["residual_rms_reduction"]:5.1f} % '
              f'{"ok" if ok else "WRONG"}', flush=True)
    names = [*CAUSES[:-1], 'unexplained']
    print(f'\n{label}: {right}/{cases} named right ({100 * right / cases:.0f} %); rows: truth, '
          'columns: named')
    print(f'{"":18s}' + ''.join(f'{n[:10]:>11s}' for n in names))
    for truth in CAUSES:
        print(f'{truth:18s}' + ''.join(f'{confusion[truth][n]:11d}' for n in names))
    for cause, errs in perr.items():
        print(f'  {cause:18s} parameter error: median {100 * sorted(errs)[len(errs) // 2]:.1f} %, '
              f'max {100 * max(errs):.1f} % over {len(errs)}')
    print(f'  analysis wall time per case (3 bags of {duration:g} s): median '
          f'{sorted(times)[len(times) // 2]:.1f} s, max {max(times):.1f} s')


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument('--cases', type=int, default=40)
    ap.add_argument('--duration', type=float, default=60.0)
    ap.add_argument('--rig', default=None)
    ap.add_argument('--only', choices=('10', '14'), default=None)
    args = ap.parse_args()
    from vss_ros.rig import config_path
    if args.only in (None, '10'):
        run(load_rig(args.rig), args.cases, args.duration, 1000, '10 bit / 200 Hz')
    if args.only in (None, '14'):
        run(load_rig(config_path('vsaut2_14bit.yaml')), args.cases, args.duration, 5000,
            '14 bit / 400 Hz')


if __name__ == '__main__':
    main()
