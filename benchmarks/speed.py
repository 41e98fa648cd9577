"""Speed: EKF + update-law step time, offline replay and plant simulation vs real time.

Run: ``python benchmarks/speed.py``. Targets: step <= 20 us, replay >= 500x, plant >= 200x
real time at a 1 kHz or finer mechanics step. Compiled kernels (numba) are warmed first.
``--baseline DIR`` runs this script and the one of another checkout (DIR, e.g. a ``git
worktree`` of an earlier commit) alternately, ``--rounds`` times each, and prints their
figures side by side: the machine's load then moves both alike.
"""
from __future__ import annotations

import argparse
import os
from pathlib import Path
import re
import subprocess
import sys
import time

import numpy as np

from vss_ros.estimator import Estimator, EstimatorConfig
from vss_ros.pipeline import estimate
from vss_ros.rig import load_rig
from vss_ros.svf import StateVariableFilter
from vss_ros.update_law import wall_torque_rate
from vss_ros_sim.plant import simulate, Wall


def best_of(fn, repeat=5):
    times = []
    for _ in range(repeat):
        t0 = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t0)
    return min(times)


def main() -> None:
    tabulate()


def tabulate(args=None, echo=print) -> list[tuple]:
    """The figures as a table: [(columns, rows, notes)], a row per printed line (what, the
    figure, the target); ``echo`` is given each printed line when ready. ``args``: none."""
    rows = []

    def row(what: str, figure: str, target: str, line: str) -> None:
        rows.append([what, figure, target])
        echo(line)
    rig = load_rig()
    rec = simulate(rig, 60.0, wall=Wall(1000.0, 2.0))
    for label, cfg in (('EKF only', EstimatorConfig()),
                       ('EKF + update law', EstimatorConfig(alpha_k=300.0, alpha_d=300.0))):
        est = Estimator(rig, cfg)
        svf = StateVariableFilter(2 * np.pi * 15, 0.9, rig.ts, channels=3)
        phys = rig.physics_array()
        z = np.empty(4)
        u = np.zeros(2)

        def live_loop(n=4000):
            for k in range(n):
                y = rec.y[k]
                s = svf.step(y)
                z[:3] = y
                z[3] = s[1, 0]
                est.step(z, u, wall_torque_rate(s, phys, True))
        live_loop(50)
        t = best_of(live_loop, 3) / 4000
        what = ('one live sample (SVF + update-law inputs + EKF update/predict, the Python '
                'calls the node makes)')
        row(f'{label}: {what}', f'{1e6 * t:.1f} us', '',
            f'{label:18s}: {what} {1e6 * t:6.1f} us')
    from vss_ros.estimator.predict import ekf_predict
    from vss_ros.estimator.update import ekf_update
    from vss_ros.update_law import N_UL
    est = Estimator(rig, EstimatorConfig(alpha_k=300.0, alpha_d=300.0))
    est.step(np.array([0.1, 0.019, 0.11, np.nan]), u, np.full(N_UL, np.nan))
    cfgv, qc = est.cfg, est.qc
    x, P, mem, buf = est.x, est.P, est.mem, est.buf
    yv, sv = np.empty(5), np.empty(5)
    ul = np.array([0.01, 0.1, 0.2, 0.1, 0.2, 1.0, 0.1])
    zz = np.array([0.1, 0.019, 0.11, 0.0])
    u4 = np.array([u[0], u[1], 0.0, 0.0])    # setpoints, the drives at them (``drive``)

    def kernel_loop(n=20000):
        for _ in range(n):
            ekf_update(x, P, zz, cfgv, phys, mem, yv, sv)
            ekf_predict(x, P, u4, ul, cfgv, phys, qc, mem, buf)
    kernel_loop(10)
    t = best_of(kernel_loop, 3) / 20000
    what = 'EKF + update law kernel step (update + predict, compiled)'
    row(what, f'{1e6 * t:.2f} us', '<= 20 us', f'{what}: {1e6 * t:6.2f} us (target <= 20 us)')
    estimate(rig, rec.t, rec.y, rec.t, rec.u)
    t = best_of(lambda: estimate(rig, rec.t, rec.y, rec.t, rec.u), 3)
    what = f'offline replay (SVF + EKF + UL) of 60 s at {rig.sample_rate:g} Hz'
    figure = f'{t * 1e3:.1f} ms = {60.0 / t:.0f}x real time'
    row(what, figure, '>= 500x', f'{what}: {figure} (target >= 500x)')
    rig14 = load_rig().replace(sample_rate=400.0, output_encoder_bits=14)
    rec14 = simulate(rig14, 60.0)
    t = best_of(lambda: estimate(rig14, rec14.t, rec14.y, rec14.t, rec14.u), 3)
    figure = f'{60.0 / t:.0f}x real time'
    row('offline replay at 400 Hz', figure, '', f'offline replay at 400 Hz: {figure}')
    for sub, label in ((None, 'default 0.25 ms'), (5, '1 ms'), (50, '0.1 ms')):
        simulate(rig, 1.0, substeps=sub)
        t = best_of(lambda: simulate(rig, 60.0, wall=Wall(1000.0, 2.0), substeps=sub), 3)
        what = f'plant simulation, 60 s, mechanics step {label}'
        figure = f'{t * 1e3:.1f} ms = {60.0 / t:.0f}x real time'
        row(what, figure, '>= 200x at <= 1 ms', f'{what}: {figure} (target >= 200x at <= 1 ms)')
    for rate in (200.0, 1000.0):
        step, changes = change_step(rate)
        what = (f'the step that finds a wall change at {rate:g} Hz (10 bit; the record re-run '
                'from each candidate change point)')
        figure = f'{1e3 * step:.1f} ms, once per change ({changes} changes)'
        row(what, figure, '', f'{what}: {figure}')
    return [(['measurement', 'figure', 'target'], rows, [])]


def change_step(rate: float) -> tuple[float, int]:
    """Longest live step [s] (the node's Estimator.step) over a 10-bit recording whose wall
    changes twice (1000 -> 200 -> 1000 N/m), after the first sample, and the changes found."""
    from vss_ros.pipeline import command_index
    from vss_ros.profiles import Profile
    from vss_ros.svf import discretise, svf_run, SvfConfig
    from vss_ros_sim.scenarios import encoder_rig
    rig = encoder_rig(10, rate)
    walls = [(0.0, Wall(1000.0, 2.0)), (20.0, Wall(200.0, 2.0)), (30.0, Wall(1000.0, 2.0))]
    rec = simulate(rig, 40.0, kvsa_reference=400.0, wall=walls,
                   profile=Profile(kind='random', seed=3))
    svf = SvfConfig()
    states = svf_run(*discretise(svf.wn, svf.a, rig.ts), np.ascontiguousarray(rec.y))
    ci = command_index(rec.t, rec.t, rig)
    u = np.where(ci[:, None] >= 0, rec.u[np.clip(ci, 0, None)], 0.0)
    phys = rig.physics_array()
    est = Estimator(rig)
    worst = 0.0
    for k in range(rec.t.shape[0]):
        z = np.array([*rec.y[k], states[k, 1, 0]])
        ul = wall_torque_rate(states[k], phys, True)
        t0 = time.perf_counter()
        est.step(z, u[k], ul)
        if k > 0:
            worst = max(worst, time.perf_counter() - t0)
    return worst, est.wall_changes


FIGURES = (('live sample, EKF only [us]', r'EKF only +: .*?([\d.]+) us'),
           ('live sample, EKF + update law [us]', r'EKF \+ update law +: .*?([\d.]+) us'),
           ('kernel step [us]', r'kernel step .*?: +([\d.]+) us'),
           ('replay 200 Hz [x real time]', r'of 60 s at 200 Hz: .*?= (\d+)x'),
           ('replay 400 Hz [x real time]', r'replay at 400 Hz: (\d+)x'))


def side_by_side(baseline: Path, rounds: int) -> None:
    """This checkout's figures and ``baseline``'s, each measured by its own script in a
    fresh interpreter, alternately."""
    here = Path(__file__).resolve().parent.parent
    runs = {'baseline': [], 'this': []}
    for _ in range(rounds):
        for label, tree in (('baseline', baseline.resolve()), ('this', here)):
            env = dict(os.environ, PYTHONPATH=str(tree))
            out = subprocess.run([sys.executable, str(tree / 'benchmarks' / 'speed.py')],
                                 cwd=tree, env=env, capture_output=True, text=True,
                                 check=True).stdout
            runs[label].append([float(m.group(1)) if (m := re.search(rx, out)) else
                                float('nan') for _, rx in FIGURES])
    print(f'{"figure":38s} {"baseline (each round)":>28s} {"this (each round)":>28s} '
          f'{"this / baseline (medians)":>26s}')
    for i, (name, _) in enumerate(FIGURES):
        b = [r[i] for r in runs['baseline']]
        t = [r[i] for r in runs['this']]
        print(f'{name:38s} {", ".join(f"{v:g}" for v in b):>28s} '
              f'{", ".join(f"{v:g}" for v in t):>28s} {np.median(t) / np.median(b):26.3f}')
    print(f'baseline: {baseline}; {rounds} rounds, alternating; {os.cpu_count()} cores')


if __name__ == '__main__':
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument('--baseline', type=Path, default=None,
                    help='another checkout whose own speed.py to run alternately with this')
    ap.add_argument('--rounds', type=int, default=2, help='runs of each with --baseline')
    a = ap.parse_args()
    if a.baseline:
        side_by_side(a.baseline, a.rounds)
    else:
        main()
