"""The unknown wall's first second, by output-encoder resolution (the 10-bit
offsets' far lean). The same 36 recordings per rig (wall -5, -1, +1, +5 mm off the rig
file's place, nine random motions each, Kw 1000 N/m, Dw 2 N s/m, Kvsa 400, 200 Hz, 60 s,
the position unknown with a 10 mm width) on an output encoder of 10, 12, 14 bit and of
24 bit (the reading exact). Prints, over the 36, the mean and spread of the wall place's
error just after the contact was found (the sample after the re-run), 0.3 s after it, at
10 s and at 60 s, with the filter's own median sd; Dw 0.3 s after it; Kw's error at the end
and how many are within 1 %.

What it shows: the filter takes the wall far in its first 0.3 s on every quantised rig and
the data take it back; at 10 bit they do so only slowly, which is the lean of the 10-bit
offsets in ``benchmarks/tracking.py``.

Run: ``python benchmarks/first_contact.py [--bits 10 12 14 24]``.
"""
from __future__ import annotations

import argparse
from multiprocessing import Pool
import os
import time

import numpy as np

from vss_ros.estimator import EstimatorConfig, State
from vss_ros.pipeline import estimate
from vss_ros.profiles import Profile
from vss_ros_sim.plant import simulate, Wall
from vss_ros_sim.scenarios import encoder_rig

OFFSETS = (-0.005, -0.001, 0.001, 0.005)    # [m] the wall off the rig file's place
MOTIONS = range(3, 12)                      # random-motion seeds
KW = 1000.0


def run(job: tuple[int, float, int]) -> list[float]:
    """One recording: [xw0 error (mm) after the re-run, at +0.3 s, 10 s, 60 s; the filter's
    xw0 sd (mm) at those times; Dw at +0.3 s; Kw error (%) at the end]."""
    bits, off, seed = job
    rig = encoder_rig(bits, 200.0)
    if bits > 16:
        rig = rig.replace(q1_resolution=1e-10, q2_resolution=1e-10)
    rest = rig.wall_rest + off
    rec = simulate(rig, 60.0, kvsa_reference=400.0, wall=Wall(KW, 2.0, rest),
                   profile=Profile(kind='random', seed=seed))
    res = estimate(rig, rec.t, rec.y, rec.t, rec.u, EstimatorConfig(wall_rest_std=0.01))
    k0 = int(np.searchsorted(res.t, res.first_contact()))
    idx = [k0 + 1, k0 + int(0.3 * rig.sample_rate), int(10.0 * rig.sample_rate),
           len(rec.t) - 1]
    err = [1e3 * (res.x[i, State.WALL_REST] - rest) for i in idx]
    sd = [1e3 * np.sqrt(res.var[i, State.WALL_REST]) for i in idx]
    return err + sd + [res.x[idx[1], State.DW], 100.0 * (res.x[-1, State.KW] / KW - 1.0)]


def arguments() -> argparse.ArgumentParser:
    """The command line's options."""
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument('--bits', type=int, nargs='+', default=[10, 12, 14, 24])
    return ap


def tabulate(args: argparse.Namespace, echo=print) -> list[tuple]:
    """The table: [(columns, rows, notes)], each cell as printed (padded; one space between
    cells), the notes the line under it; ``echo`` is given each printed line when ready."""
    t0 = time.time()
    columns = [f'{"encoder":>8s}', f'{"found":>20s}', f'{"+0.3 s":>20s}', f'{"10 s":>20s}',
               f'{"60 s":>20s}', f'{"Dw +0.3 s":>10s}', f'{"Kw err end":>16s}',
               f'{"within 1 %":>10s}']
    echo(' '.join(columns))
    rows = []
    with Pool(min(2, os.cpu_count() or 1)) as pool:
        for bits in args.bits:
            jobs = [(bits, off, seed) for off in OFFSETS for seed in MOTIONS]
            a = np.array(pool.map(run, jobs))
            cells = [f'{a[:, j].mean():+.2f}+-{a[:, j].std():.2f} ({np.median(a[:, 4 + j]):.2f})'
                     for j in range(4)]
            kw = a[:, 9]
            rows.append([f'{bits:>5d} bit', *(f'{c:>20s}' for c in cells),
                         f'{a[:, 8].mean():10.1f}', f'{kw.mean():+7.2f}+-{kw.std():.2f} %',
                         f'{int((np.abs(kw) < 1.0).sum()):>5d} of {len(kw)}'])
            echo(' '.join(rows[-1]))
    notes = ["Wall place error [mm]: mean+-spread over the recordings (the filter's median sd); "
             '"found": the sample after the contact was found and the window re-run. '
             f'Wall time {time.time() - t0:.1f} s.']
    echo(notes[0])
    return [(columns, rows, notes)]


def main() -> None:
    tabulate(arguments().parse_args())


if __name__ == '__main__':
    main()
