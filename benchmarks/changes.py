"""A wall that changes in contact, judged against the information bound.

For a softer wall (Kw 1000 -> 200 at 30 s), a stiffer one (200 -> 1000) and a contact lost
for a second then a new wall (Kw 200 from 31 s), on the 200 Hz rig (10 and 12 bit, parasitic
effects) and the 400 Hz 14-bit rig, random motions, Kvsa 400, 60 s, with the wall's place
known to the filter (``wall_rest_std`` 0) and learnt (0.005 m): the filter's Kw error at 2,
5, 10 and 15 s after the change against sd_B(t), the white-noise Cramer-Rao sd of Kw from the
data since the change (``information.information``: Kw, Dw unknown, and the place too where
it is learnt; everything else given), with

- ``|e|/sd_B max``: the worst |Kw error| / sd_B(t) over the samples from 2 s after the change
  (target <= 3), over all motions;
- ``cover``: the share of those samples whose 95 % interval holds the true Kw (the worst
  motion's; target >= 90 %);
- ``RMS/sd_B @10``: RMS over the motions of the error / sd_B at 10 s after (target <= 1.5);
- ``to 2 %``: from the change until Kw stays within 2 % (median, worst over the motions),
  and ``2 % late``: the samples where sd_B <= 0.7 % but Kw is beyond 2 % (target 0).

Run: ``python benchmarks/changes.py [--seeds 4] [--only TEXT]`` (about a minute a case).
"""
from __future__ import annotations

import argparse
import math
from multiprocessing import Pool
import os
import time

from information import information
import numpy as np
from tracking import Case, R10, R14, recording

from vss_ros.estimator import EstimatorConfig, State, Z95
from vss_ros.pipeline import estimate
from vss_ros_sim.plant import Wall
from vss_ros_sim.scenarios import encoder_rig, PARASITIC, time_to_2pc

AT = (2.0, 5.0, 10.0, 15.0)     # [s] after the change the errors are shown at
KNOWN, LEARNT = EstimatorConfig(wall_rest_std=0.0), EstimatorConfig(wall_rest_std=0.005)


def cases() -> list[tuple[Case, bool]]:
    """(case, place learnt) for every row."""
    out = []
    for rig, effects, b in ((R10, PARASITIC, '10 bit'),
                            (encoder_rig(12, 200.0), PARASITIC, '12 bit'),
                            (R14, None, '14 bit')):
        steps = [
            (f'Kw 1000 -> 200 at 30 s, {b}', [(0.0, Wall(1000.0, 2.0)), (30.0, Wall(200.0, 2.0))],
             30.0, 200.0),
            (f'Kw 200 -> 1000 at 30 s, {b}', [(0.0, Wall(200.0, 2.0)), (30.0, Wall(1000.0, 2.0))],
             30.0, 1000.0),
            (f'lost 30-31 s, then Kw 200, {b}', [(0.0, Wall(1000.0, 2.0)),
                                                (30.0, Wall(1000.0, 2.0, 1.0)),
                                                (31.0, Wall(200.0, 2.0))], 31.0, 200.0),
        ]
        for name, walls, tc, kw in steps:
            for learnt in (False, True):
                cfg = LEARNT if learnt else KNOWN
                out.append((Case(name + (', place learnt' if learnt else ', place known'), rig,
                                 walls, tc, kw, 2.0, cfg, effects=effects), learnt))
    return out


def _with_wall(c: Case, theta: np.ndarray) -> list:
    """The case's walls with the last set to ``theta`` (Kw, Dw[, place offset, m])."""
    w = c.walls[-1][1]
    rest = c.rig.wall_rest if w.rest is None else w.rest
    if len(theta) > 2:
        rest += theta[2]
    return c.walls[:-1] + [(c.walls[-1][0], Wall(theta[0], theta[1], rest))]


def bound(c: Case, seed: int, learnt: bool, t: np.ndarray) -> np.ndarray:
    """sd_B(t) of Kw (relative) at the times ``t`` after the change [s]: the Fisher
    information of the 24-bit reading from the change to then (the place unknown too where
    ``learnt``)."""
    fine = c.rig.replace(output_encoder_bits=24)
    n_par = 3 if learnt else 2

    def reading(th):
        rec = recording(c, seed, _with_wall(c, th), fine)
        return rec.t, rec.y[:, 0]
    out = []
    theta = np.array([c.kw, c.dw, 0.0][:n_par])
    # one set of derivative recordings; the information over growing spans
    cache = {}

    def cached(th):
        key = tuple(th)
        if key not in cache:
            cache[key] = reading(th)
        return cache[key]
    for dt in t:
        F = information(cached, theta, c.t_change, c.t_change + dt, c.rig.r_resolution)
        out.append(math.sqrt(np.linalg.inv(F)[0, 0]) / c.kw)
    return np.array(out)


def job(a: tuple[Case, bool, int]) -> dict:
    """One motion of one row: errors, sd_B, coverage, time to 2 %."""
    c, learnt, seed = a
    rec = recording(c, seed)
    res = estimate(c.rig, rec.t, rec.y, rec.t, rec.u, c.config)
    late = rec.t >= c.t_change + 2.0
    grid = np.arange(2.0, 60.0 - c.t_change + 1e-9, 1.0)
    sd_grid = bound(c, seed, learnt, grid)
    tl = rec.t[late] - c.t_change
    sd = np.interp(tl, grid, sd_grid)
    err = (res.kw[late] - c.kw) / c.kw
    cover = float(np.mean(np.abs(res.kw[late] - c.kw) <= Z95 * np.sqrt(res.var[late, State.KW])))
    at = [float(np.interp(c.t_change + a, rec.t, (res.kw - c.kw) / c.kw)) for a in AT]
    sd_at = [float(np.interp(a, grid, sd_grid)) for a in AT]
    after = rec.t >= c.t_change
    return {'err_at': at, 'sd_at': sd_at, 'zmax': float(np.max(np.abs(err) / sd)),
            'cover': cover, 'late': int(np.sum((sd <= 0.007) & (np.abs(err) > 0.02))),
            't2': time_to_2pc(rec.t[after], res.kw[after], c.kw, c.t_change, c.rig.ts)}


def arguments() -> argparse.ArgumentParser:
    """The command line's options."""
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument('--seeds', type=int, default=4, help='random motions per row (seeds 0..)')
    ap.add_argument('--only', default='', help='only the rows whose name contains this text')
    return ap


def _line(cells: list[str]) -> str:
    return ' '.join(cells)


def tabulate(args: argparse.Namespace, echo=print) -> list[tuple]:
    """The table: [(columns, rows, notes)], each cell as printed (padded), the note the line
    under it; ``echo`` is given each printed line when ready."""
    t_start = time.time()
    todo = [(c, learnt) for c, learnt in cases() if args.only in c.name]
    jobs = [(c, learnt, s) for c, learnt in todo for s in range(args.seeds)]
    with Pool(min(os.cpu_count() or 1, 2)) as pool:
        flat = pool.map(job, jobs)
    columns = [f'{"change":44s}'] + [f'{f"err/sd_B @{a:g}s":>17s}' for a in AT] + [
        f'{"|e|/sd_B max":>12s}', f'{"cover":>6s}', f'{"RMS/sd_B @10":>12s}',
        f'{"to 2 %: median, worst":>21s}', f'{"2 % late":>8s}']
    echo(_line(columns))
    rows = []
    for i, (c, _) in enumerate(todo):
        rs = flat[i * args.seeds:(i + 1) * args.seeds]
        cells = [f'{c.name:44s}']
        for j in range(len(AT)):
            e = np.array([r['err_at'][j] for r in rs])
            s = np.array([r['sd_at'][j] for r in rs])
            cells.append(f'{100 * math.sqrt(np.mean(e ** 2)):6.2f}/{100 * np.median(s):.2f} %'
                         .rjust(17))
        z10 = np.array([r['err_at'][2] / r['sd_at'][2] for r in rs])
        t2 = [r['t2'] for r in rs]
        cells += [f'{max(r["zmax"] for r in rs):12.2f}',
                  f'{100 * min(r["cover"] for r in rs):5.1f}%',
                  f'{math.sqrt(np.mean(z10 ** 2)):12.2f}',
                  f'{np.median(t2):10.2f}s {max(t2):8.2f}s',
                  f'{sum(r["late"] for r in rs):8d}']
        rows.append(cells)
        echo(_line(cells))
    notes = [f'err/sd_B: RMS over {args.seeds} random motions of the relative Kw error / median '
             'sd_B (the white-noise Cramer-Rao sd of Kw from the data since the change; the '
             'place unknown too where it is learnt) at that time after the change. |e|/sd_B '
             'max, cover (worst motion): over the samples from 2 s after the change. 2 % late: '
             'samples with sd_B <= 0.7 % and |Kw error| > 2 %. Wall time '
             f'{time.time() - t_start:.1f} s.']
    echo(notes[0])
    return [(columns, rows, notes)]


def main() -> None:
    tabulate(arguments().parse_args())


if __name__ == '__main__':
    main()
