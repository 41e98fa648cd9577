"""The estimator on recordings it was not built with: ``vss_ros_sim.reference_plant``
(docs/model.md §1 integrated by scipy, no code shared with ``plant``, ideal drives, written to a
bag with rosbags directly, wall-clock stamps, no rig metadata), read back and replayed as
``vss replay`` does.

Scenarios: the report's (the 0.5 Hz sine of q2, Kvsa 400 unless said) and an unknown world's
(a wall off the rig file's place, found in the data with a 10 mm prior; a stiffness step
while in contact; Dw 500 with the pull-only clip active); then those again on a slower
multi-sine from rest, mostly a few mm in the wall. Columns: Kw's error at the end,
Dw at the end with its 95 % interval, the share of samples (from 10 s, or 0.5 s after a
change, in contact) whose 95 % intervals hold Kw and Dw, and for a change the time from it
until Kw stays within 2 %.

Run: ``python benchmarks/reference.py`` (about three minutes on two cores).
"""
from __future__ import annotations

from dataclasses import dataclass, replace
from multiprocessing import Pool
import os
from pathlib import Path
import tempfile
import time

import numpy as np

from vss_ros.bag import read_recording
from vss_ros.estimator import EstimatorConfig, State
from vss_ros.pipeline import EstimateResult
from vss_ros.replay import replay
from vss_ros.rig import DEFAULT_RIG, load_rig
from vss_ros_sim.reference_plant import (
    read_rig_yaml,
    ReferenceRecording,
    ReferenceWall,
    simulate_reference,
    wall_at,
    write_reference_bag,
)
from vss_ros_sim.scenarios import coverage, time_to_2pc

XW0 = read_rig_yaml(DEFAULT_RIG)['wall_rest']


@dataclass(frozen=True)
class Case:
    name: str
    bits: int
    rate: float
    walls: tuple[ReferenceWall, ...]
    kvsa: float = 400.0
    wall_rest_std: float = 0.0
    report: str = ''
    frequencies: tuple[float, ...] = (0.5,)     # [Hz] of q2's sweep (the report's sine)


def _wall(kw: float, dw: float = 2.0, off: float = 0.0, t: float = 0.0) -> ReferenceWall:
    return ReferenceWall(kw, dw, XW0 + off, t)


def _offsets(bits: int, rate: float, offsets: tuple[float, ...]) -> list[Case]:
    """A 1000 N/m wall ``offsets`` [m] off the rig file's place, found with a 10 mm prior."""
    return [Case(f'{bits} bit, wall {1e3 * off:+.0f} mm (width 10 mm)', bits, rate,
                 (_wall(1000.0, off=off),), wall_rest_std=0.01) for off in offsets]


def _step(k0: float, k1: float, bits: int, rate: float) -> Case:
    """Kw ``k0`` -> ``k1`` [N/m] at 30 s."""
    return Case(f'Kw {k0:.0f} -> {k1:.0f} at 30 s, {bits} bit', bits, rate,
                (_wall(k0), _wall(k1, t=30.0)))


CASES = [
    Case('ideal 400 Hz, Kw 1000', 24, 400.0, (_wall(1000.0),), report='~0.5 %'),
    Case('ideal 400 Hz, Kw 200', 24, 400.0, (_wall(200.0),), report='< 0.5 %'),
    Case('10 bit 200 Hz, Kvsa 200', 10, 200.0, (_wall(1000.0),), 200.0, report='within 3 %'),
    Case('10 bit 200 Hz, Kvsa 400', 10, 200.0, (_wall(1000.0),), report='-1 .. +3.5 %'),
    Case('10 bit 200 Hz, Kvsa 800', 10, 200.0, (_wall(1000.0),), 800.0, report='within 3 %'),
    Case('10 bit 200 Hz, Kw 200', 10, 200.0, (_wall(200.0),), report='2.5 %'),
    Case('14 bit 400 Hz, Dw 2', 14, 400.0, (_wall(1000.0),), report='Dw good'),
    Case('14 bit 400 Hz, Dw 50', 14, 400.0, (_wall(1000.0, 50.0),), report='Dw 2 %'),
    Case('14 bit 400 Hz, Dw 500 (clip)', 14, 400.0, (_wall(1000.0, 500.0),),
         report='Dw ~490'),
    *_offsets(10, 200.0, (-0.005, 0.001, 0.005)),
    *_offsets(14, 400.0, (0.001,)),
    _step(1000.0, 200.0, 10, 200.0),
    _step(200.0, 1000.0, 10, 200.0),
    _step(1000.0, 200.0, 14, 400.0),
]
# a slower motion, shallower in the wall, from rest: five cosines (incommensurate, 0.17-1.37
# Hz) over the same range of q2
MULTI = (0.17, 0.31, 0.53, 0.89, 1.37)
CASES += [replace(c, name=f'multi-sine: {c.name}', frequencies=MULTI, report='') for c in (
    *_offsets(10, 200.0, (-0.005, -0.001, 0.001, 0.005)),
    _step(1000.0, 200.0, 10, 200.0),
    _step(200.0, 1000.0, 10, 200.0),
    _step(1000.0, 200.0, 14, 400.0),
    Case('14 bit 400 Hz, Dw 500 (clip)', 14, 400.0, (_wall(1000.0, 500.0),)),
)]
DURATION = 60.0


def simulated(case: Case, walls: tuple[ReferenceWall, ...] | None = None,
              bits: int | None = None) -> ReferenceRecording:
    """The case's recording (``walls``, ``bits``: others than the case's)."""
    return simulate_reference(read_rig_yaml(DEFAULT_RIG), DURATION, list(walls or case.walls),
                              kvsa=case.kvsa, frequencies=case.frequencies,
                              bits=bits or case.bits, rate=case.rate)


def replayed(case: Case) -> tuple[ReferenceRecording, EstimateResult]:
    """The case's recording, and its replay as ``vss replay`` does it (through a bag)."""
    rec = simulated(case)
    rig = load_rig().replace(output_encoder_bits=case.bits, sample_rate=case.rate)
    with tempfile.TemporaryDirectory() as tmp:
        bag = Path(tmp) / 'ref'
        write_reference_bag(bag, rec)
        data = read_recording(bag, rig)
    return rec, replay(data, rig, EstimatorConfig(wall_rest_std=case.wall_rest_std))


def run(case: Case) -> tuple:
    """(Kw error %, Dw, Dw low, Dw high, Kw cover, Dw cover, time to 2 % or NaN, clip share)."""
    yaml_rig = read_rig_yaml(DEFAULT_RIG)
    rec, res = replayed(case)
    t = rec.t
    walls = [wall_at(rec.walls, tk) for tk in t]
    kw_true = np.array([w.stiffness for w in walls])
    dw_true = np.array([w.damping for w in walls])
    delta = rec.state[:, 0] * yaml_rig['lever_length'] - np.array([w.rest for w in walls])
    contact = delta > 0.0
    change = rec.walls[-1].t
    late = (t >= (change + 0.5 if change > 0 else 10.0)) & contact
    kc = coverage(res.kw[late], res.var[late, State.KW], kw_true[late])
    dc = coverage(res.dw[late], res.var[late, State.DW], dw_true[late])
    after = t >= change
    to2 = (time_to_2pc(t[after], res.kw[after], kw_true[-1], change, 1.0 / case.rate)
           if change > 0 else np.nan)
    raw = kw_true * delta + dw_true * yaml_rig['lever_length'] * rec.state[:, 1]
    clip = float(np.mean(raw[contact] < 0.0)) if contact.any() else 0.0
    dw, lo, hi = res.final('dw')
    return (100.0 * (res.kw[-1] - kw_true[-1]) / kw_true[-1], dw, lo, hi, kc, dc, to2, clip)


def tabulate(args=None, echo=print) -> list[tuple]:
    """The table: [(columns, rows, notes)], the notes the lines under it; ``echo`` is given
    each printed line (a Markdown table) when ready. ``args``: none, there are no options."""
    start = time.time()
    with Pool(min(os.cpu_count() or 1, len(CASES))) as pool:
        out = pool.map(run, CASES)
    columns = ['scenario (reference plant, 60 s; the 0.5 Hz sine unless said)', 'report',
               'Kw error', 'Dw [95 %]', 'Kw covered', 'Dw covered', 'to 2 %', 'clip active']
    echo('| ' + ' | '.join(columns) + ' |')
    echo('|' + '---|' * len(columns))
    rows = []
    for case, (ke, dw, lo, hi, kc, dc, to2, clip) in zip(CASES, out):
        to2_s = '' if np.isnan(to2) else f'{to2:.2f} s'
        rows.append([case.name, case.report, f'{ke:+.3f} %', f'{dw:.2f} [{lo:.1f}, {hi:.1f}]',
                     f'{100 * kc:.1f} %', f'{100 * dc:.1f} %', to2_s, f'{100 * clip:.0f} %'])
        echo('| ' + ' | '.join(rows[-1]) + ' |')
    notes = [f'Wall time {time.time() - start:.0f} s.']
    echo('')
    echo(notes[0])
    return [(columns, rows, notes)]


def main() -> None:
    tabulate()


if __name__ == '__main__':
    main()
