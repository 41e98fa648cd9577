"""How much the output reading can tell: the unknown world's targets against the information bound.

For ``tracking.py``'s scenarios on the 200 Hz rig (the four wall offsets, the softer step,
the lost contact and the stiffer step) and its nine motions, the Cramer-Rao bound on Kw at
the time the target names (2 s after a change; the end of the 60 s for an offset): the
Fisher information of the output reading, with the plant simulated with that reading exact
(24 bit), its sensitivity to the wall's Kw, Dw (and the place, for the offsets) taken by
central differences, and the reading's error taken as white noise of the quantisation's
variance ``q^2 / 12``. Everything else is given to the bound as known: the motion, the
drives, the state at the change, the time of the change, the parasitic effects. Beside it,
what a Gaussian error of the bound's sd makes of the target (the chance of being within
it), and the filter's own error at the same time over the same motions.

A quantised reading's error is bounded and a function of the signal, not white noise: the
bound is the information of a rig whose reading errs like noise of the same size, not a
limit a filter that knew the plant to a fraction of an encoder step could not pass. The
filter does not know the plant that well (the belt's and the frame's damping are not in
its model) and works with the reading as noise of that variance, inflated where the lever
is slow.

``--reference``: the same for ``reference.py``'s 10-bit cases on the independent plant (the
report's sine, and the multi-sine with two more motions: its five frequencies moved), the
reading there exact at 24 bit as well.

``truth_bound`` gives the same bound for any recording with truth (the project's plant,
``reference_plant``, a bag with ``ground_truth``) without simulating it again: the reading's
sensitivity to the wall's Kw, Dw and place, integrated along the true motion (the drives'
q1, q2 as given, the output linearised about its true path, its wall in contact), from the
time the wall began to a given time; ``tracking.py`` and ``unseen.py`` print it beside each
row. It is sd_B: what a reading of white error q^2/12 could tell, a guide to what a filter
may reach; not a limit for a deterministic quantiser (the readings of a 10-bit encoder admit
a set of walls several times narrower on some motions).

Run: ``python benchmarks/information.py [--bits 10 | --reference]`` (the second about 12
minutes on two cores).
"""
from __future__ import annotations

import argparse
from dataclasses import replace
import math
from multiprocessing import Pool
import os
import time

import numpy as np
import reference
from tracking import Case, cases, recording

from vss_ros.model import series_stiffness, zero_deflection_stiffness
from vss_ros.output_model import TRUTH_NAMES
from vss_ros.pipeline import estimate
from vss_ros.rig import Rig
from vss_ros_sim.plant import Wall
from vss_ros_sim.reference_plant import wall_at

MOTIONS = range(9)          # the motions: tracking.py's own and its --seeds 8
STEPS = (2.0, 0.5, 1e-5)    # finite-difference half steps: Kw [N/m], Dw [N s/m], place [m]
# reference.py's multi-sine and the same with its frequencies moved [Hz]
MULTI_MOTIONS = (reference.MULTI, (0.13, 0.29, 0.47, 0.71, 1.19), (0.19, 0.37, 0.61, 0.97, 1.53))


def _with_wall(c: Case, theta: np.ndarray):
    """The case's walls with the one the target is about set to ``theta`` (Kw, Dw[,
    place offset from the case's own, m])."""
    def moved(w: Wall) -> Wall:
        rest = w.rest + theta[2] if len(theta) > 2 else w.rest
        return Wall(theta[0], theta[1], rest)
    if isinstance(c.walls, list):
        return c.walls[:-1] + [(c.walls[-1][0], moved(c.walls[-1][1]))]
    return moved(c.walls)


def information(reading, theta: np.ndarray, t_from: float, t_end: float,
                step: float) -> np.ndarray:
    """The Fisher information over [t_from, t_end) [s] of an output reading quantised in
    ``step`` [rad] on the wall parameters ``theta`` (Kw, Dw[, place]): ``reading(theta)``
    gives the exact reading (times [s], r [rad]), its derivatives are taken by central
    differences (half steps STEPS), its error as white noise of ``step^2 / 12``."""
    cols = []
    for i in range(len(theta)):
        r = []
        for sign in (1.0, -1.0):
            th = np.array(theta, dtype=float)
            th[i] += sign * STEPS[i]
            t, ri = reading(th)
            r.append(ri)
        cols.append((r[0] - r[1]) / (2.0 * STEPS[i]))
    J = np.array(cols).T
    m = (t >= t_from) & (t < t_end)
    return J[m].T @ J[m] / (step ** 2 / 12.0)


def fisher(c: Case, seed_offset: int, t_end: float, n_par: int) -> np.ndarray:
    """The reading's Fisher information over [t_change, t_end) on the wall's first
    ``n_par`` parameters (Kw, Dw, place offset), the plant simulated at 24 bit."""
    fine = c.rig.replace(output_encoder_bits=24)

    def reading(th: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        rec = recording(c, seed_offset, _with_wall(c, th), fine)
        return rec.t, rec.y[:, 0]
    return information(reading, np.array([c.kw, c.dw, 0.0][:n_par]), c.t_change, t_end,
                       c.rig.r_resolution)


def truth_bound(rig: Rig, t: np.ndarray, r: np.ndarray, rd: np.ndarray, q1: np.ndarray,
                q2: np.ndarray, walls: np.ndarray, t_from: float, t_end: float) -> dict:
    """sd_B: the Cramer-Rao sd of the wall's Kw [N/m] and Dw [N s/m] at ``t_end`` [s] from
    the output reading since ``t_from`` (the wall's start), its error white of ``q^2/12``:
    ``{'kw', 'dw'}`` with the place known, ``{'kw_unknown', 'dw_unknown'}`` with it unknown
    too. ``t`` (n,) [s], the true ``r`` [rad], ``rd`` [rad/s], ``q1`` [m], ``q2`` [rad] and
    ``walls`` (n, 3) the true wall (Kw, Dw, place) at each sample.

    The sensitivity ``s = dr/dtheta`` of the output to (Kw, Dw, place), linearised about the
    true path: ``J s'' = -(K_eff + c L^2 Kw) s - (D + c L^2 Dw) s' - c L (delta, L r_dot,
    -Kw)`` with ``c`` 1 where the
    wall pushes, ``delta = r L - place``, ``K_eff`` the spring in series with the belt;
    integrated exactly over each sample with the coefficients held."""
    L, J, D = rig.lever_length, rig.output_inertia, rig.output_damping
    k0 = np.array([zero_deflection_stiffness(a, rig.spring_stiffness, rig.pivot_travel)
                   for a in q1])
    phi = q2 - r
    keff = np.array([series_stiffness(k * math.cos(2.0 * p), rig.belt_stiffness)
                     for k, p in zip(k0, phi)])
    kw, dw, rest = walls[:, 0], walls[:, 1], walls[:, 2]
    delta = r * L - rest
    force = kw * delta + dw * L * rd
    c = ((delta > 0.0) & (force > 0.0)).astype(float)
    idx = np.flatnonzero((t >= t_from - 1e-9) & (t < t_end))
    big = np.zeros((idx.size, 5, 5))        # [A B; 0 0] ts per sample
    big[:, 0, 1] = 1.0
    big[:, 1, 0] = -(keff[idx] + c[idx] * L * L * kw[idx]) / J
    big[:, 1, 1] = -(D + c[idx] * L * L * dw[idx]) / J
    big[:, 1, 2:] = -(c[idx] * L / J)[:, None] * np.column_stack(
        [delta[idx], L * rd[idx], -kw[idx]])
    e = _expm(big * rig.ts)
    s = np.zeros((2, 3))                    # [s, s'] per parameter
    S = np.empty((idx.size, 3))
    for i in range(idx.size):
        S[i] = s[0]
        s = e[i, :2, :2] @ s + e[i, :2, 2:]
    F = S.T @ S / (rig.r_resolution ** 2 / 12.0)
    known = np.linalg.inv(F[:2, :2])
    full = np.linalg.inv(F)
    return {'kw': math.sqrt(known[0, 0]), 'dw': math.sqrt(known[1, 1]),
            'kw_unknown': math.sqrt(full[0, 0]), 'dw_unknown': math.sqrt(full[1, 1])}


def _expm(a: np.ndarray, squarings: int = 12, order: int = 10) -> np.ndarray:
    """Matrix exponentials of a stack ``a`` (n, m, m): scaling and squaring of a Taylor
    series (the stack's norms here up to a few hundred)."""
    x = a / 2.0 ** squarings
    e = np.broadcast_to(np.eye(a.shape[1]), a.shape).copy()
    term = e.copy()
    for j in range(1, order + 1):
        term = term @ x / j
        e = e + term
    for _ in range(squarings):
        e = e @ e
    return e


def plant_bound(rig: Rig, rec, t_from: float, t_end: float) -> dict:
    """``truth_bound`` of a ``vss_ros_sim.plant`` recording (its truth and wall schedule)."""
    tr = rec.truth
    col = {n: tr[:, i] for i, n in enumerate(TRUTH_NAMES)}
    steps = rec.meta.get('wall', {})
    steps = steps if isinstance(steps, list) else [{'t': 0.0, **steps}]
    walls = np.zeros((rec.t.size, 3))
    for st in steps:
        rest = st.get('rest')
        walls[rec.t - rec.t[0] >= st.get('t', 0.0) - 1e-12] = [
            st['stiffness'], st['damping'], rig.wall_rest if rest is None else rest]
    return truth_bound(rig, rec.t - rec.t[0], col['r'], col['r_dot'], col['q1'], col['q2'],
                       walls, t_from, t_end)


def reference_bound(rig: Rig, rec, t_from: float, t_end: float) -> dict:
    """``truth_bound`` of a ``reference_plant`` recording (its state and walls)."""
    walls = np.array([[w.stiffness, w.damping, w.rest]
                      for w in (wall_at(rec.walls, tk) for tk in rec.t)])
    st = rec.state
    return truth_bound(rig, rec.t, st[:, 0], st[:, 1], st[:, 2], st[:, 3], walls, t_from, t_end)


def bag_bound(rig: Rig, data, t_from: float, t_end: float) -> dict:
    """``truth_bound`` of a bag with ``ground_truth`` (``bag.read_recording``)."""
    tr = data.truth
    walls = np.column_stack([tr['kw'], tr['dw'], tr['wall_rest']])
    return truth_bound(rig, data.t - data.t[0], tr['r'], tr['r_dot'], tr['q1'], tr['q2'],
                       walls, t_from, t_end)


def kw_sd(F: np.ndarray) -> float:
    """The Cramer-Rao sd of Kw [N/m] from the information ``F``."""
    return math.sqrt(np.linalg.inv(F)[0, 0])


def filter_error(c: Case, seed_offset: int, t_end: float) -> float:
    """The filter's relative Kw error at ``t_end`` [s] on the quantised recording."""
    rec = recording(c, seed_offset)
    res = estimate(c.rig, rec.t, rec.y, rec.t, rec.u, c.config)
    k = min(int(round(t_end * c.rig.sample_rate)), rec.t.size - 1)
    return (res.kw[k] - c.kw) / c.kw


def job(args: tuple[Case, int, float]) -> tuple[float, float, float]:
    """(bound with the place known, with it unknown (NaN: not an offset), filter error)."""
    c, s, t_end = args
    offset = not isinstance(c.walls, list)
    F = fisher(c, s, t_end, 3 if offset else 2)
    unknown = kw_sd(F) / c.kw if offset else math.nan
    return kw_sd(F[:2, :2]) / c.kw, unknown, filter_error(c, s, t_end)


def reference_job(args: tuple[reference.Case, float]) -> tuple[float, float, float]:
    """``job`` for a ``reference.py`` case, its last wall the one the target is about."""
    c, t_end = args
    last = c.walls[-1]
    offset = len(c.walls) == 1
    n_par = 3 if offset else 2

    def reading(th: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        wall = replace(last, stiffness=th[0], damping=th[1],
                       rest=th[2] if offset else last.rest)
        rec = reference.simulated(c, c.walls[:-1] + (wall,), bits=24)
        return rec.t, rec.readings[:, 0]
    F = information(reading, np.array([last.stiffness, last.damping, last.rest][:n_par]),
                    last.t, t_end, 2.0 * math.pi / 2 ** c.bits)
    rec, res = reference.replayed(c)
    k = min(int(round(t_end * c.rate)), rec.t.size - 1)
    unknown = kw_sd(F) / last.stiffness if offset else math.nan
    return (kw_sd(F[:2, :2]) / last.stiffness, unknown,
            (res.kw[k] - last.stiffness) / last.stiffness)


def reference_rows() -> list[tuple[str, float, float, list]]:
    """reference.py's 10-bit offsets (1 % at the end) and stiffness steps (2 % 2 s after):
    (name, from [s], to [s], target, jobs: one per motion)."""
    rows = []
    for c in reference.CASES:
        if c.bits != 10 or not ('wall' in c.name or 'Kw' in c.name and '->' in c.name):
            continue
        motions = MULTI_MOTIONS if c.frequencies == reference.MULTI else (c.frequencies,)
        t_from, t_end, tol = ((c.walls[-1].t, c.walls[-1].t + 2.0, 0.02) if len(c.walls) > 1
                              else (0.0, reference.DURATION, 0.01))
        rows.append((c.name, t_from, t_end, tol,
                     [(replace(c, frequencies=f), t_end) for f in motions]))
    return rows


def tracking_rows(bits: int) -> list[tuple[str, float, float, list]]:
    """tracking.py's offsets and stiffness steps on the 200 Hz rig, as ``reference_rows``."""
    rows = []
    for c in cases(bits):
        if c.rig.sample_rate != 200.0:
            continue
        if isinstance(c.walls, list) and 'Kw' in c.name and 'fresh' not in c.name:
            span = (c.t_change, c.t_change + 2.0, 0.02)     # within 2 % 2 s after
        elif c.name.startswith('wall'):
            span = (0.0, 60.0, 0.01)                        # within 1 % at the end
        else:
            continue
        rows.append((c.name, *span, [(c, s, span[1]) for s in MOTIONS]))
    return rows


def any_job(args: tuple) -> tuple[float, float, float]:
    """``job`` or ``reference_job``, by the case's kind."""
    return reference_job(args) if isinstance(args[0], reference.Case) else job(args)


def within(sd: float, tol: float) -> float:
    """Chance that a Gaussian error of sd ``sd`` is within ``tol``."""
    return math.erf(tol / (sd * math.sqrt(2.0)))


def arguments() -> argparse.ArgumentParser:
    """The command line's options."""
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument('--bits', type=int, default=10, help='output encoder bits (200 Hz rig)')
    ap.add_argument('--reference', action='store_true',
                    help="reference.py's 10-bit cases on the independent plant instead")
    return ap


def _line(cells: list[str]) -> str:
    """A row as printed: the case, the bound's cells, the filter's, split by ``|``."""
    return ' | '.join(' '.join(cells[i:j]) for i, j in ((0, 2), (2, 5), (5, 7)))


def tabulate(args: argparse.Namespace, echo=print) -> list[tuple]:
    """The table: [(columns, rows, notes)], each cell as printed (padded; the ``|`` between
    the groups not a column), the notes the line under it; ``echo`` is given each printed
    line when ready."""
    t_start = time.time()
    rows = reference_rows() if args.reference else tracking_rows(args.bits)
    with Pool(min(os.cpu_count() or 1, 4)) as pool:
        flat = pool.map(any_job, [j for *_, jobs in rows for j in jobs])
    out = []
    for *_, jobs in rows:
        out.append(np.array(flat[:len(jobs)]))
        flat = flat[len(jobs):]
    bits = 10 if args.reference else args.bits
    columns = [f'{"scenario":48s}', f'{"target":>16s}', f'{"bound sd: place known":>22s}',
               f'{"unknown":>17s}', f'{"P(target)":>9s}', f'{"filter RMS":>10s}',
               f'{"within":>6s}']
    echo(_line(columns))
    cells = []
    for (name, t_from, t_end, tol, _), res in zip(rows, out):
        known, unknown, err = res[:, 0], res[:, 1], res[:, 2]
        sd = unknown if np.all(np.isfinite(unknown)) else known
        p = np.mean([within(s, tol) for s in sd])
        unk = (f'{100 * np.median(unknown):.2f} [{100 * unknown.min():.2f}, '
               f'{100 * unknown.max():.2f}]' if np.all(np.isfinite(unknown)) else '-')
        target = f'{100 * tol:.0f} % at {t_end - t_from:.0f} s'
        cells.append([f'{name:48s}', f'{target:>16s}',
                      f'{100 * np.median(known):9.2f} [{100 * known.min():.2f}, '
                      f'{100 * known.max():.2f}] %', f'{unk:>17s}', f'{100 * p:8.0f}%',
                      f'{100 * math.sqrt(np.mean(err ** 2)):9.2f}%',
                      f'{int(np.sum(np.abs(err) <= tol)):3d}/{len(err)}'])
        echo(_line(cells[-1]))
    notes = [f'bound sd: median [min, max] over the motions of the Cramer-Rao sd '
             'of Kw (relative) with the reading as white noise of q^2/12, the rest known (place '
             'known: Kw and Dw unknown; unknown: the place too). P(target): the mean chance that '
             'an error of that sd is within the target. Filter: its Kw error at the same time '
             f'(RMS; how many within). {bits} bit, 200 Hz. Wall time '
             f'{time.time() - t_start:.1f} s.']
    echo(notes[0])
    return [(columns, cells, notes)]


def main() -> None:
    tabulate(arguments().parse_args())


if __name__ == '__main__':
    main()
