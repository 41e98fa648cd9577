"""Accuracy table of the report's scenarios: the report's figure beside ours.

Run: ``python benchmarks/accuracy.py [--seeds N]``. Seed 0 is the report's 0.5 Hz sine;
seeds 1..N are smooth random motions, used for the spread and the NEES check (the 95 %
intervals must contain the truth about 95 % of the time).
"""
from __future__ import annotations

import argparse
import math
import time

import numpy as np
from scipy.stats import chi2

from vss_ros_sim.scenarios import run, scenarios


def arguments() -> argparse.ArgumentParser:
    """The command line's options."""
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument('--seeds', type=int, default=5, help='random-motion seeds per scenario')
    ap.add_argument('--only', default=None, help='run scenarios whose name contains this')
    return ap


def tabulate(args: argparse.Namespace, echo=print) -> list[tuple]:
    """The table: [(columns, rows, notes)], each cell as printed (padded; one space between
    cells), the notes the lines under it; ``echo`` is given each printed line when ready."""
    t0 = time.time()
    rows = []
    columns = [f'{"scenario":48s}', f'{"report":28s}', f'{"target":22s}', f'{"Kw RMS":>8s}',
               f'{"Kw final":>10s}', f'{"2% in":>6s}', f'{"Dw final [95 %]":>24s}',
               f'{"seeds Kw RMS":>14s}', f'{"cover":>6s}', f'{"NEES":>5s}']
    echo(' '.join(columns))
    cells = []
    for sc in scenarios():
        if args.only and args.only not in sc.name:
            continue
        o = run(sc, 0)
        others = [run(sc, s) for s in range(1, args.seeds + 1)]
        allo = [o, *others]
        cover_kw = np.mean([x.kw_low <= sc.kw <= x.kw_high for x in allo])
        nees = np.mean([x.nees_kw for x in allo])
        seeds_rms = np.mean([x.kw_rms for x in others]) if others else math.nan
        dw = f'{o.dw_final:7.2f} [{o.dw_low:6.1f},{o.dw_high:6.1f}]'
        cells.append([f'{sc.name:48s}', f'{sc.report:28s}', f'{sc.target:22s}',
                      f'{100 * o.kw_rms:7.3f}%', f'{o.kw_final:10.1f}',
                      f'{o.t_within_2pct:5.2f}s', f'{dw:>24s}', f'{100 * seeds_rms:13.3f}%',
                      f'{100 * cover_kw:5.0f}%', f'{nees:5.2f}'])
        echo(' '.join(cells[-1]))
        rows.append((sc, o, others))
    n = len(rows) * (args.seeds + 1)
    lo, hi = chi2.ppf([0.025, 0.975], n) / n
    notes = [f'NEES: mean of (Kw_hat - Kw)^2 / P_kw over runs; consistent filters give ~1 '
             f'(95 % band for the mean over all {n} runs: {lo:.2f} .. {hi:.2f}).',
             f'Kw RMS after t = 20 s, seed 0 (0.5 Hz sine); "2% in": time from first contact '
             f'until Kw stays within 2 %. Wall time {time.time() - t0:.1f} s.']
    echo('')
    for note in notes:
        echo(note)
    return [(columns, cells, notes)]


def main() -> None:
    tabulate(arguments().parse_args())


if __name__ == '__main__':
    main()
