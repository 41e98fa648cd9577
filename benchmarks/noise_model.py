"""The filter's noise model against the rig's: where the damping estimate's lean comes from,
and a rig with more unmodelled torque than the filter assumes.

1. The lean.

Dw is the canary for timing errors (docs/model.md §2.4): any delay between the reading and
the model reads as wall damping of about ``Kvsa delay / L^2``. On an unchanged wall (Kw 1000, Dw 2,
Kvsa 400, 200 Hz, random motion, no parasitic effects) the estimate leans high where the
reading is coarse, and the filter's r lags the true r as a delay would. This benchmark
takes that apart, one change at a time, over a few motions:

- the reading: exact (24 bit), quantised (14, 12 bit), or exact plus white noise of the
  12-bit quantisation's variance ``q^2 / 12`` (the filter told it is white: no inflation);
- the filter: as configured, with Kw and Dw given (kw0, dw0 exact, no variance), or with a
  tenth of its process noise (``torque_noise``, ``q_velocity_noise``);
- the plant: as simulated (no disturbance), or with the unmodelled torque the filter's
  ``torque_noise`` assumes (the plant's ``torque_disturbance`` effect, 2 mNm/sqrt(Hz)).

Columns: Dw at the end (median [min, max] over the motions) and its sd; the least share of
samples from 10 s on whose 95 % interval holds Dw 2; the r lag: the slope of the filter's
r error on the true rate in contact (a delay of that many ms; without the disturbance
only: with it the true rate carries noise no causal filter follows).

2. A plant with the unmodelled torque the filter assumes (2 mNm/sqrt(Hz)) and with three
times that, Kw 1000, Dw 2, 60 s, the 14-bit rig at 400 and 200 Hz, the 12-bit one and the
10-bit one (with the parasitic effects): the torque noise as given
(``torque_noise_learn_time`` 0) against learnt from the innovations (the default). Columns:
walls learnt afresh in the 60 s (the rig file's wall is exact here, so every one is a
change detected where there was none), Kw's error at the end (worst), the least share of
samples from 10 s on whose interval holds Kw, the same for Dw, and the torque noise the
filter ended with (median).

Run: ``python benchmarks/noise_model.py [--motions 3] [--duration 40]`` (``--duration``:
part 1's recordings).
"""
from __future__ import annotations

import argparse
from dataclasses import replace
from multiprocessing import Pool
import os
import time

import numpy as np

from vss_ros.effects import Effects
from vss_ros.estimator import EstimatorConfig, State
from vss_ros.pipeline import estimate
from vss_ros.profiles import Profile
from vss_ros_sim.plant import simulate, TRUTH_NAMES, Wall
from vss_ros_sim.scenarios import coverage, encoder_rig, PARASITIC

DW = 2.0
DISTURBED = Effects(torque_disturbance=EstimatorConfig().torque_noise)
KNOWN = dict(kw0=1000.0, dw0=DW, kw0_std=1e-6, dw0_std=1e-6, kw_noise=0.0, dw_noise=0.0)
QUIET = dict(torque_noise=0.1 * EstimatorConfig().torque_noise,
             q_velocity_noise=0.1 * EstimatorConfig().q_velocity_noise)
WHITE = dict(quantisation_aware=False)
# (label, bits the filter is told, reading: 'quantised' or 'white', filter settings, effects)
ROWS = [
    ('24 bit', 24, 'quantised', {}, None),
    ('14 bit', 14, 'quantised', {}, None),
    ('12 bit', 12, 'quantised', {}, None),
    ('12 bit, no inflation', 12, 'quantised', WHITE, None),
    ('exact + white noise of 12 bit', 12, 'white', WHITE, None),
    ('  ... Kw, Dw given', 12, 'white', {**WHITE, **KNOWN}, None),
    ('  ... a tenth of the process noise', 12, 'white', {**WHITE, **QUIET}, None),
    ('  ... plant disturbed', 12, 'white', WHITE, DISTURBED),
    ('14 bit, plant disturbed', 14, 'quantised', {}, DISTURBED),
    ('12 bit, plant disturbed', 12, 'quantised', {}, DISTURBED),
]
I_R, I_RD, I_C = (TRUTH_NAMES.index(n) for n in ('r', 'r_dot', 'contact'))


def _recording(rig, duration: float, motion: int, effects):
    """The unchanged wall (Kw 1000 N/m, Dw 2) on random motion ``motion``, Kvsa 400."""
    return simulate(rig, duration, kvsa_reference=400.0, wall=Wall(1000.0, DW),
                    profile=Profile(kind='random', seed=3 + motion), effects=effects)


def lean(args: tuple) -> tuple[float, float, float, float]:
    """Dw at the end, its sd, Dw coverage from 10 s, r lag [ms] of one row on one motion."""
    (_label, bits, reading, settings, effects), motion, duration = args
    told = encoder_rig(bits, 200.0)
    plant_rig = told if reading == 'quantised' else encoder_rig(24, 200.0)
    rec = _recording(plant_rig, duration, motion, effects)
    y = rec.y.copy()
    if reading == 'white':
        rng = np.random.default_rng(motion)
        y[:, 0] += rng.normal(0.0, told.r_resolution / np.sqrt(12.0), y.shape[0])
    res = estimate(told, rec.t, y, rec.t, rec.u, EstimatorConfig(**settings))
    late = rec.t >= 10.0
    touch = late & (rec.truth[:, I_C] > 0.0)
    err = res.x[touch, State.R] - rec.truth[touch, I_R]
    lag = -np.polyfit(rec.truth[touch, I_RD], err, 1)[0] * 1e3
    cover = coverage(res.dw[late], res.var[late, State.DW], DW)
    return res.dw[-1], float(np.sqrt(res.var[-1, State.DW])), cover, lag


# (label, bits, rate [Hz], parasitic effects); disturbances in units of torque_noise
RIGS = [('14 bit, 400 Hz', 14, 400.0, False), ('14 bit, 200 Hz', 14, 200.0, False),
        ('12 bit, 200 Hz', 12, 200.0, False), ('10 bit, 200 Hz, parasitic', 10, 200.0, True)]
TIMES = (1.0, 3.0)
LEARN = (0.0, EstimatorConfig().torque_noise_learn_time)


def noisier(args: tuple) -> tuple[float, ...]:
    """Walls learnt afresh, Kw error [%], Kw and Dw coverage from 10 s, Dw, torque
    noise at the end [Nm/sqrt(Hz)] of one rig, disturbance and learning on one motion."""
    (_label, bits, rate, parasitic), times, learn, motion = args
    rig = encoder_rig(bits, rate)
    torque = times * EstimatorConfig().torque_noise
    effects = replace(PARASITIC if parasitic else Effects(), torque_disturbance=torque)
    rec = _recording(rig, 60.0, motion, effects)
    res = estimate(rig, rec.t, rec.y, rec.t, rec.u,
                   EstimatorConfig(torque_noise_learn_time=learn))
    late = rec.t >= 10.0
    return (res.restarts().size, 100.0 * (res.kw[-1] - 1000.0) / 1000.0,
            coverage(res.kw[late], res.var[late, State.KW], 1000.0), res.dw[-1],
            coverage(res.dw[late], res.var[late, State.DW], DW), res.torque_noise)


def arguments() -> argparse.ArgumentParser:
    """The command line's options."""
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument('--motions', type=int, default=3)
    ap.add_argument('--duration', type=float, default=40.0, help="[s] per part 1's recording")
    return ap


def tabulate(a: argparse.Namespace, echo=print) -> list[tuple]:
    """The two tables: [(columns, rows, notes)], the notes their captions (and the wall time
    [s] at the end); ``echo`` is given each printed line (Markdown tables) when ready."""
    start = time.time()
    jobs = [(row, m, a.duration) for row in ROWS for m in range(a.motions)]
    jobs2 = [(rig, times, learn, m) for rig in RIGS for times in TIMES for learn in LEARN
             for m in range(a.motions)]
    with Pool(min(os.cpu_count() or 1, len(jobs))) as pool:
        out = np.array(pool.map(lean, jobs)).reshape(len(ROWS), a.motions, 4)
        out2 = np.array(pool.map(noisier, jobs2)).reshape(len(RIGS), len(TIMES), len(LEARN),
                                                          a.motions, 6)
    parts = []
    caption = (f'Dw {DW:g} N s/m on an unchanged wall (Kw 1000 N/m, Kvsa 400, 200 Hz), '
               f'{a.motions} motions of {a.duration:g} s')
    columns = ['reading / filter / plant', 'Dw at the end', 'Dw sd', 'Dw covered (least)',
               'r lag']
    echo(caption)
    echo('')
    echo('| ' + ' | '.join(columns) + ' |')
    echo('|' + '---|' * len(columns))
    rows = []
    for row, o in zip(ROWS, out):
        dw, sd, cover, lag = o.T
        lag_s = f'{np.median(lag):.3f} ms' if row[4] is None else '-'
        rows.append([row[0], f'{np.median(dw):.2f} [{dw.min():.2f}, {dw.max():.2f}]',
                     f'{np.median(sd):.2f}', f'{100 * cover.min():.0f} %', lag_s])
        echo('| ' + ' | '.join(rows[-1]) + ' |')
    parts.append((columns, rows, [caption]))
    tn = EstimatorConfig().torque_noise
    caption = (f'A plant with more unmodelled torque: Kw 1000 N/m, Dw {DW:g}, 60 s, '
               f'{a.motions} motions; torque_noise {1e3 * tn:g} mNm/sqrt(Hz) as given | learnt')
    columns = ['rig', 'plant [mNm/sqrt(Hz)]', 'walls re-learnt', 'Kw error, worst',
               'Kw covered (least)', 'Dw at the end', 'Dw covered (least)',
               'torque noise at the end']
    echo('')
    echo(caption)
    echo('')
    echo('| ' + ' | '.join(columns) + ' |')
    echo('|' + '---|' * len(columns))
    rows = []
    for rig, per_rig in zip(RIGS, out2):
        for times, per_times in zip(TIMES, per_rig):
            cells = [[] for _ in range(6)]
            for o in per_times:
                rs, kerr, kc, dw, dc, tq = o.T
                cells[0].append(f'{rs.max():.0f}')
                cells[1].append(f'{kerr[np.argmax(np.abs(kerr))]:+.2f} %')
                cells[2].append(f'{100 * kc.min():.0f} %')
                cells[3].append(f'{np.median(dw):.2f} [{dw.min():.2f}, {dw.max():.2f}]')
                cells[4].append(f'{100 * dc.min():.0f} %')
                cells[5].append(f'{1e3 * np.median(tq):.2f}')
            rows.append([rig[0], f'{1e3 * times * tn:g}', *(' / '.join(c) for c in cells)])
            echo('| ' + ' | '.join(rows[-1]) + ' |')
    notes = [caption, f'{time.time() - start:.0f} s']
    echo('')
    echo(notes[1])
    parts.append((columns, rows, notes))
    return parts


def main() -> None:
    tabulate(arguments().parse_args())


if __name__ == '__main__':
    main()
