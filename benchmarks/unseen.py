"""The estimator on rigs, walls and motions none of the other benchmarks uses: each draw a
random encoder and rate (10 bit 200 / 400 Hz, 12 bit 400 Hz, 14 bit 400 / 1000 Hz), wall
(Kw 100-5000 N/m and Dw 1-200 N s/m, log-uniform, anywhere within +-5 mm of the rig file's
place), Kvsa 200-800 Nm/rad, motion (random, sine or multisine, 0.3-2 Hz, 0.03-0.08 rad
about 0.12-0.18 rad) and half of them with the parasitic effects; the position is unknown
(``wall_rest_std`` 10 mm; ``--wall-rest-std 0``: the estimator as shipped, the rig file's
place tested on the data). A method tuned to the other benchmarks' few motions shows here
where it is not general.

Prints per draw and in sum: the contact found in the data (missed, more than 0.5 s late,
before the true contact), Kw at the end, the share of samples from 0.5 s after the contact
whose 95 % interval holds the true Kw, and the draws where that share is below 90 %; beside
Kw the bound sd_B of the recording at the end, the place unknown (``information.truth_bound``)
and the error in it, and in sum the targets against it: |Kw err| <= max(1 %, 3 sd_B), the
final 95 % interval holding the truth, no wider than 3 x 1.96 sd_B, RMS(err / sd_B).

``--torque T``: the plant's output feels a white torque of T Nm/sqrt(Hz) as well
(``torque_disturbance``; the estimator assumes 0.002).

Run: ``python benchmarks/unseen.py [--draws 120] [--duration 30] [--first 0] [--torque 0]
[--wall-rest-std 0.01] [--quiet]``.
"""
from __future__ import annotations

import argparse
from dataclasses import replace
from multiprocessing import Pool
import os
import time

from information import plant_bound
import numpy as np

from vss_ros.effects import Effects
from vss_ros.estimator import EstimatorConfig, State
from vss_ros.pipeline import estimate
from vss_ros.profiles import Profile
from vss_ros_sim.plant import simulate, Wall
from vss_ros_sim.scenarios import coverage, encoder_rig, PARASITIC

RIGS = ((10, 200.0), (14, 400.0), (12, 400.0), (10, 400.0), (14, 1000.0))


def draw(k: int) -> dict:
    """The k-th draw's rig, wall, Kvsa, motion and effects (reproducible)."""
    g = np.random.default_rng(1000 + k)
    bits, rate = RIGS[g.integers(len(RIGS))]
    d = {'draw': k, 'bits': int(bits), 'rate': rate,
         'kw': float(np.exp(g.uniform(np.log(100.0), np.log(5000.0)))),
         'dw': float(np.exp(g.uniform(np.log(1.0), np.log(200.0)))),
         'kvsa': float(g.uniform(200.0, 800.0))}
    off = float(g.uniform(-0.005, 0.005)) if g.random() < 0.5 else 0.0
    kind = ('random', 'sine', 'multisine')[g.integers(3)]
    d['profile'] = Profile(kind=kind, seed=int(g.integers(100)),
                           frequency=float(g.uniform(0.3, 2.0)),
                           amplitude=float(g.uniform(0.03, 0.08)),
                           center=float(g.uniform(0.12, 0.18)))
    d['parasitic'] = bool(g.random() < 0.5)
    d['offset'] = off
    return d


def run(k: int, duration: float = 30.0, torque: float = 0.0, width: float = 0.01) -> dict:
    d = draw(k)
    rig = encoder_rig(d['bits'], d['rate'])
    rest = rig.wall_rest + d['offset']
    effects = replace(PARASITIC if d['parasitic'] else Effects(), torque_disturbance=torque)
    rec = simulate(rig, duration, kvsa_reference=d['kvsa'],
                   wall=Wall(d['kw'], d['dw'], rest), profile=d['profile'], effects=effects)
    res = estimate(rig, rec.t, rec.y, rec.t, rec.u, EstimatorConfig(wall_rest_std=width))
    d['t_contact'] = rec.first_contact()
    d['sd_b'] = plant_bound(rig, rec, 0.0, duration)['kw_unknown'] / d['kw']
    d['holds'] = bool(res.final('kw')[1] <= d['kw'] <= res.final('kw')[2])
    found = res.first_contact()
    d['delay'] = np.inf if found is None else found - d['t_contact']
    d['kw_err'] = float(res.kw[-1] / d['kw'] - 1.0)
    d['kw_sd'] = float(np.sqrt(res.var[-1, State.KW]) / d['kw'])
    late = rec.t >= (found if found is not None else duration) + 0.5
    d['cover'] = coverage(res.kw[late], res.var[late, State.KW], d['kw']) if late.any() else 0.0
    return d


def arguments() -> argparse.ArgumentParser:
    """The command line's options."""
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument('--draws', type=int, default=120)
    ap.add_argument('--first', type=int, default=0, help='the first draw')
    ap.add_argument('--duration', type=float, default=30.0, help='[s] per recording')
    ap.add_argument('--torque', type=float, default=0.0,
                    help="[Nm/sqrt(Hz)] the plant's unmodelled white torque at the output")
    ap.add_argument('--wall-rest-std', type=float, default=0.01,
                    help="[m] the estimator's wall_rest_std (0: as shipped)")
    ap.add_argument('--quiet', action='store_true', help='the sum only')
    return ap


def tabulate(args: argparse.Namespace, echo=print) -> list[tuple]:
    """The table: [(columns, rows, notes)], each cell as printed (padded; one space between
    cells), the notes the lines under it; ``echo`` is given each printed line when ready
    (with ``--quiet`` the sum only, the rows still returned)."""
    t0 = time.time()
    ks = range(args.first, args.first + args.draws)
    with Pool(min(2, os.cpu_count() or 1)) as pool:
        rows = pool.starmap(run, [(k, args.duration, args.torque, args.wall_rest_std)
                                   for k in ks])
    columns = [f'{"draw":>4s}', f'{"rig":>12s}', f'{"Kw":>7s}', f'{"Dw":>6s}', f'{"Kvsa":>5s}',
               f'{"offset":>7s}', f'{"motion":>16s}', 'par', f'{"found":>7s}',
               f'{"Kw err":>7s}', f'{"+- sd":>6s}', f'{"cover":>6s}', f'{"sd_B":>6s}',
               f'{"err/sd_B":>8s}']
    cells = []
    for d in rows:
        p = d['profile']
        flag = ' <' if d['cover'] < 0.9 else ''
        cells.append([f'{d["draw"]:4d}', f'{d["bits"]:3d} bit {d["rate"]:4.0f}',
                      f'{d["kw"]:7.0f}', f'{d["dw"]:6.1f}', f'{d["kvsa"]:5.0f}',
                      f'{1e3 * d["offset"]:+5.1f}mm',
                      f'{p.kind[:5]:>5s} {p.frequency:.2f} Hz {p.amplitude:.3f}',
                      'yes' if d['parasitic'] else ' no', f'{d["delay"]:+6.3f}s',
                      f'{100 * d["kw_err"]:+6.2f}%', f'{100 * d["kw_sd"]:5.2f}%',
                      f'{100 * d["cover"]:5.1f}%{flag}', f'{100 * d["sd_b"]:5.2f}%',
                      f'{d["kw_err"] / d["sd_b"]:+8.2f}'])
    if not args.quiet:
        for line in (columns, *cells):
            echo(' '.join(line))
    delay = np.array([d['delay'] for d in rows])
    found = np.isfinite(delay)
    err = np.abs([d['kw_err'] for d in rows])[found]
    cover = np.array([d['cover'] for d in rows])
    notes = [f'{len(rows)} draws, {args.duration:g} s each: contact missed '
             f'{int(np.sum(~found))}, found > 0.5 s late {int(np.sum(delay[found] > 0.5))}, '
             f'before the true contact {int(np.sum(delay[found] < -0.02))}; |Kw err| at the '
             f'end median {100 * np.median(err):.2f} %, 90th percentile '
             f'{100 * np.quantile(err, 0.9):.2f} %; Kw covered >= 90 % of the time on '
             f'{int(np.sum(cover >= 0.9))} of {len(rows)} (worst {100 * cover.min():.1f} %). '
             f'Wall time {time.time() - t0:.0f} s.']
    echo(notes[0])
    e = np.array([d['kw_err'] for d in rows])
    sd_b = np.array([d['sd_b'] for d in rows])
    sd = np.array([d['kw_sd'] for d in rows])
    fixed = np.array([d['offset'] == 0.0 and not d['parasitic'] for d in rows])

    def rms(a):
        return float(np.sqrt(np.mean(a ** 2))) if a.size else np.nan
    notes.append(
        f'against sd_B at {args.duration:g} s (place unknown): |Kw err| <= max(1 %, 3 sd_B) on '
        f'{int(np.sum(np.abs(e) <= np.maximum(0.01, 3.0 * sd_b)))} of {len(rows)}; the 95 % '
        f'interval holds Kw on {int(sum(d["holds"] for d in rows))}, no wider than 3 x 1.96 '
        f'sd_B on {int(np.sum(sd <= 3.0 * sd_b))}; RMS(err / sd_B) '
        f'{np.sqrt(np.mean((e / sd_b) ** 2)):.2f} (median |err| / sd_B '
        f"{np.median(np.abs(e) / sd_b):.2f}); on the draws at the rig file's place without "
        f'effects {rms(e[fixed] / sd_b[fixed]):.2f}.')
    echo(notes[-1])
    return [(columns, cells, notes)]


def main() -> None:
    tabulate(arguments().parse_args())


if __name__ == '__main__':
    main()
