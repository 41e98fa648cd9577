"""The estimator in a world it does not know: walls elsewhere, walls that change, a wall
that can only pull. Prints, per scenario on the plant simulation: time until Kw
stays within 2 % after the change, Kw and Dw errors at the end, and the share of samples
from 0.5 s after the change on whose 95 % interval holds the true Kw; for the scenario's
own random motion and, beside it, over ``--seeds`` further motions (median and worst).

Beside each row the bound sd_B of its own recording at 60 s (``information.truth_bound``; the
place unknown where the estimator learns it) and the error in it.

Run: ``python benchmarks/tracking.py [--seeds 8] [--bits 10] [--only TEXT] [--false-changes]
[--missed-changes] [--oracle]``. 60 s per recording.
"""
from __future__ import annotations

import argparse
from dataclasses import dataclass, replace
import time

import numpy as np

from vss_ros.estimator import EstimatorConfig, State
from vss_ros.pipeline import estimate
from vss_ros.profiles import Profile
from vss_ros.rig import load_rig, Rig
from vss_ros_sim.plant import simulate, Wall
from vss_ros_sim.scenarios import coverage, encoder_rig, PARASITIC, time_to_2pc

R10, R14 = encoder_rig(10, 200.0), encoder_rig(14, 400.0)
UNKNOWN = EstimatorConfig(wall_rest_std=0.01)


@dataclass
class Case:
    name: str
    rig: Rig
    walls: object
    t_change: float             # [s] the change (first contact for the offsets)
    kw: float                   # true Kw after it [N/m]
    dw: float                   # true Dw after it [N s/m]
    config: EstimatorConfig = EstimatorConfig()
    profile: Profile = Profile(kind='random', seed=3)
    effects: object = PARASITIC


def cases(bits: int = 10) -> list[Case]:
    """The scenarios; ``bits``: the output encoder of the 200 Hz rig (the report's 10)."""
    coarse = R10 if bits == 10 else encoder_rig(bits, 200.0)   # the 200 Hz rig
    b = f'{bits} bit'
    out = []
    for off in (-0.005, -0.001, 0.001, 0.005):
        out.append(Case(f'wall {1e3 * off:+.0f} mm, {b} (width 10 mm)', coarse,
                        Wall(1000.0, 2.0, coarse.wall_rest + off), 0.0, 1000.0, 2.0, UNKNOWN))
    out += [
        Case(f'Kw 1000 -> 200 at 30 s, {b}', coarse,
             [(0.0, Wall(1000.0, 2.0)), (30.0, Wall(200.0, 2.0))], 30.0, 200.0, 2.0),
        Case(f'Kw 200 -> 1000 at 30 s, {b}', coarse,
             [(0.0, Wall(200.0, 2.0)), (30.0, Wall(1000.0, 2.0))], 30.0, 1000.0, 2.0),
        Case('Dw 2 -> 50 at 30 s, 14 bit', R14,
             [(0.0, Wall(1000.0, 2.0)), (30.0, Wall(1000.0, 50.0))], 30.0, 1000.0, 50.0,
             effects=None),
        Case(f'contact lost 30-31 s, then Kw 200, {b}', coarse,
             [(0.0, Wall(1000.0, 2.0)), (30.0, Wall(1000.0, 2.0, 1.0)),
              (31.0, Wall(200.0, 2.0))], 31.0, 200.0, 2.0),
        Case('Dw 500, clip active, 14 bit', R14, Wall(1000.0, 500.0), 0.0, 1000.0, 500.0,
             profile=Profile(kind='random', seed=2, frequency=2.5, amplitude=0.08),
             effects=None),
        Case(f'unchanged wall, {b} (for reference)', coarse, Wall(1000.0, 2.0), 0.0, 1000.0,
             2.0),
        # a new wall against a fresh start on it, and the same changes on the 14-bit rig
        Case(f'fresh start on Kw 200, {b} (reference)', coarse, Wall(200.0, 2.0), 0.0, 200.0,
             2.0),
        Case('Kw 1000 -> 200 at 30 s, 14 bit', R14,
             [(0.0, Wall(1000.0, 2.0)), (30.0, Wall(200.0, 2.0))], 30.0, 200.0, 2.0,
             effects=None),
        Case('contact lost 30-31 s, then Kw 200, 14 bit', R14,
             [(0.0, Wall(1000.0, 2.0)), (30.0, Wall(1000.0, 2.0, 1.0)),
              (31.0, Wall(200.0, 2.0))], 31.0, 200.0, 2.0, effects=None),
        Case('fresh start on Kw 200, 14 bit (reference)', R14, Wall(200.0, 2.0), 0.0, 200.0,
             2.0, effects=None),
    ]
    for off in (-0.001, 0.001):
        out.append(Case(f'wall {1e3 * off:+.0f} mm, 14 bit (width 10 mm)', R14,
                        Wall(1000.0, 2.0, R14.wall_rest + off), 0.0, 1000.0, 2.0, UNKNOWN,
                        effects=None))
    return out


def recording(c: Case, seed_offset: int = 0, walls=None, rig: Rig | None = None):
    """The case's 60 s recording, its motion's seed moved by ``seed_offset``; ``walls``,
    ``rig``: others than the case's."""
    profile = replace(c.profile, seed=c.profile.seed + seed_offset)
    return simulate(rig or c.rig, 60.0, kvsa_reference=400.0,
                    wall=c.walls if walls is None else walls, profile=profile,
                    effects=c.effects)


def run(c: Case, seed_offset: int = 0) -> dict:
    """One recording of the case, its motion's seed moved by ``seed_offset``."""
    rec = recording(c, seed_offset)
    res = estimate(c.rig, rec.t, rec.y, rec.t, rec.u, c.config)
    kw = res.kw
    t0 = c.t_change if c.t_change > 0.0 else (res.first_contact() or 0.0)
    after = rec.t >= t0
    t2 = time_to_2pc(rec.t[after], kw[after], c.kw, t0, c.rig.ts)
    late = rec.t >= t0 + 0.5
    cover = coverage(kw[late], res.var[late, State.KW], c.kw)
    cover_dw = coverage(res.dw[late], res.var[late, State.DW], c.dw)
    restarts = [float(t) for t in res.restarts() if t >= t0 - 1.0]
    from information import plant_bound
    b = plant_bound(c.rig, rec, c.t_change, 60.0)
    sd_b = b['kw_unknown' if c.config.wall_rest_std > 0.0 else 'kw'] / c.kw
    return {'t2': t2, 'kw': kw[-1], 'kw_err': (kw[-1] - c.kw) / c.kw, 'dw': res.dw[-1],
            'dw_err': (res.dw[-1] - c.dw) / c.dw, 'cover': cover, 'cover_dw': cover_dw,
            'restarts': restarts, 'sd_b': sd_b}


def oracle(c: Case, seed_offset: int = 0, same: bool = False) -> float:
    """Time to 2 % [s] of a fresh start at the change on the same motion with the new wall
    there throughout: how fast the new wall can be learnt once the change is known (a
    fresh start mid-motion, from rest velocities: at 14 bit it is sometimes slower than
    the detector's re-run from the recorded state). ``same``: a fresh start on the
    scenario's own recording from the change on (with what the change itself brings: a
    returning wall met at speed sets the lever ringing)."""
    rec = recording(c, seed_offset, c.walls if same else c.walls[-1][1])
    k = int(round(c.t_change * c.rig.sample_rate))
    res = estimate(c.rig, rec.t[k:], rec.y[k:], rec.t[k:], rec.u[k:], c.config)
    return time_to_2pc(rec.t[k:], res.kw, c.kw, c.t_change, c.rig.ts)


def false_changes() -> tuple[int, float]:
    """Changes detected on unchanging walls: 10 and 14 bit, Kw 200 and 1000 N/m, Dw 2 and
    50 N s/m, two random motions each, 4 minutes per recording. Returns (count, minutes)."""
    count, minutes = 0, 0.0
    for rig, effects in ((R10, PARASITIC), (R14, None)):
        for kw in (200.0, 1000.0):
            for dw in (2.0, 50.0):
                for seed in (21, 22):
                    rec = simulate(rig, 240.0, kvsa_reference=400.0, wall=Wall(kw, dw),
                                   profile=Profile(kind='random', seed=seed), effects=effects)
                    res = estimate(rig, rec.t, rec.y, rec.t, rec.u)
                    count += res.restarts().size
                    minutes += 4.0
    return count, minutes


def missed_changes() -> tuple[int, int, int]:
    """Steps 200 -> 1000 and 1000 -> 200 N/m at random times (6-14 s) on 40 motions: the
    rig file's rig on its 0.5 Hz sine and the 10-bit rig on random motions (seeds 1-40,
    parasitic effects). Returns (steps, not detected within 0.6 s, of those the ones whose
    Kw 2.5 s after the step is outside 10 % of the truth)."""
    rig = load_rig()                # the bundled rig file
    rng = np.random.default_rng(1)
    steps = missed = wrong = 0
    for seed in range(1, 41):
        for r, effects, profile in ((rig, None, Profile()),
                                    (R10, PARASITIC, Profile(kind='random', seed=seed))):
            tc = float(rng.uniform(6.0, 14.0))
            for k0, k1 in ((200.0, 1000.0), (1000.0, 200.0)):
                rec = simulate(r, tc + 4.0, kvsa_reference=400.0,
                               wall=[(0.0, Wall(k0, 2.0)), (tc, Wall(k1, 2.0))],
                               profile=profile, effects=effects)
                res = estimate(r, rec.t, rec.y, rec.t, rec.u)
                starts = res.restarts()
                steps += 1
                if not np.any((starts > tc) & (starts < tc + 0.6)):
                    missed += 1
                    late = res.kw[rec.t > tc + 2.5]
                    wrong += int(np.any(np.abs(late - k1) > 0.1 * k1))
    return steps, missed, wrong


def arguments() -> argparse.ArgumentParser:
    """The command line's options."""
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument('--seeds', type=int, default=8,
                    help="further random motions per scenario (0: the scenario's own only)")
    ap.add_argument('--false-changes', action='store_true',
                    help='also count the changes detected on 64 minutes of unchanging walls')
    ap.add_argument('--missed-changes', action='store_true',
                    help='also count the changes not detected among 160 steps of Kw')
    ap.add_argument('--oracle', action='store_true',
                    help='also a fresh start at each change (the new wall there throughout, '
                         'and on the recording itself)')
    ap.add_argument('--bits', type=int, default=10,
                    help="output encoder bits of the 200 Hz rig's scenarios (the report's 10)")
    ap.add_argument('--only', default='',
                    help='only the scenarios whose name contains this text')
    return ap


def _line(cells: list[str]) -> str:
    """A row of the scenarios' table as printed: the own motion's cells, the further motions'
    (blank without), the restarts."""
    spread = ' '.join(cells[6:10]) if any(cells[6:10]) else ''
    return ' '.join(cells[:6]) + f'  {spread}  ' + ' '.join(cells[10:])


def tabulate(args: argparse.Namespace, echo=print) -> list[tuple]:
    """The tables: [(columns, rows, notes)], the scenarios' and with ``--oracle`` the fresh
    starts', each cell as printed (padded), the notes the lines under them; ``echo`` is given
    each printed line when ready."""
    todo = [c for c in cases(args.bits) if args.only in c.name]
    t_start = time.time()
    columns = [f'{"scenario":44s}', f'{"to 2 %":>7s}', f'{"Kw err":>7s}', f'{"Dw end":>7s}',
               f'{"cover":>6s}', f'{"Dw cov":>6s}', f'{"to 2 %: median, worst":>22s}',
               f'{"|Kw err| worst":>14s}', f'{"cover worst":>11s}', f'{"Dw cov worst":>12s}',
               f'{"sd_B":>6s}', f'{"err/sd_B":>8s}', 'restarts [s]']
    echo(_line(columns))
    rows, notes, parts = [], [], []
    for c in todo:
        r = run(c)
        more = [run(c, k) for k in range(1, args.seeds + 1)]
        rs = ', '.join(f'{t:.2f}' for t in r['restarts'][:3])
        spread = ['', '', '', '']
        if more:
            t2 = [m['t2'] for m in more]
            spread = [f'{np.median(t2):10.2f}s {max(t2):9.2f}s',
                      f'{100 * max(abs(m["kw_err"]) for m in more):13.2f}%',
                      f'{100 * min(m["cover"] for m in more):10.1f}%',
                      f'{100 * min(m["cover_dw"] for m in more):11.1f}%']
        rows.append([f'{c.name:44s}', f'{r["t2"]:6.2f}s', f'{100 * r["kw_err"]:+6.2f}%',
                     f'{r["dw"]:7.1f}', f'{100 * r["cover"]:5.1f}%',
                     f'{100 * r["cover_dw"]:5.1f}%', *spread, f'{100 * r["sd_b"]:5.2f}%',
                     f'{r["kw_err"] / r["sd_b"]:+8.2f}', rs])
        echo(_line(rows[-1]))
    parts.append((columns, rows, notes))
    if args.oracle:
        caption = ('oracle: a fresh start at the change on the same motions, with the new wall '
                   'there throughout | on the recording itself (own motion; median, worst over '
                   'the further ones)')
        echo(caption)
        oracle_rows = []
        for c in todo:
            if isinstance(c.walls, list):
                cols = [f'{c.name:44s}']
                for same in (False, True):
                    t2 = [oracle(c, k, same) for k in range(1, args.seeds + 1)]
                    cols += [f'{oracle(c, 0, same):6.2f}s',
                             f'{np.median(t2):10.2f}s {max(t2):9.2f}s' if t2 else '']
                echo(f'{cols[0]} ' + ' | '.join(f'{a}  {b}' for a, b in (cols[1:3], cols[3:])))
                oracle_rows.append(cols)
        parts.append((['scenario', 'new wall throughout: own motion', 'median, worst',
                       'on the recording itself: own motion', 'median, worst'], oracle_rows,
                      [caption]))
    if args.false_changes:
        count, minutes = false_changes()
        notes.append(f'false changes: {count} in {minutes:g} minutes of unchanging walls (10 '
                     'and 14 bit, Kw 200 and 1000 N/m, Dw 2 and 50 N s/m, two motions each)')
        echo(notes[-1])
    if args.missed_changes:
        steps, missed, wrong = missed_changes()
        notes.append(f'missed changes: {missed} of {steps} steps 200 <-> 1000 N/m not detected '
                     f'within 0.6 s ({wrong} of them with Kw off by more than 10 % 2.5 s after; '
                     "the rig file's sine and 10-bit random motions, random change times)")
        echo(notes[-1])
    notes.append('to 2 %: from the change (first contact for the offsets, the clip and the fresh '
                 'starts) until Kw stays within 2 %; cover (Dw cov): samples from 0.5 s after '
                 "it whose 95 % interval holds the true Kw (Dw). Left: the scenario's own "
                 'motion; right: over '
                 f'{args.seeds} further motions (seeds +1..+{args.seeds}). The accuracy table: '
                 f'benchmarks/accuracy.py. Wall time {time.time() - t_start:.1f} s.')
    echo(notes[-1])
    return parts


def main() -> None:
    tabulate(arguments().parse_args())


if __name__ == '__main__':
    main()
