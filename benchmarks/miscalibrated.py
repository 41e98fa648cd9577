"""``vss analyze`` on rigs whose only difference from their rig file is one value (or one value
and an effect): the key named, the value found, the Kw error before and after, the wall time.

Run: ``python -m benchmarks.miscalibrated [--keys K,K] [--duration S] [--seeds N]``. Each case
(``vss_ros_sim.miscalibrated``) is 5-30 % off, a random motion at Kvsa 200, 400, 800, 10 bit,
200 Hz, wall 1000 N/m, analysed as ``vss analyze BAGS --wall-stiffness 1000`` does.
"""
from __future__ import annotations

import argparse
import tempfile
import time

from vss_ros.analysis.workflow import analyze_bags
from vss_ros.rig import load_rig
from vss_ros_sim.miscalibrated import draw, KEYS, write_bags


def run_case(case, duration: float, known_wall: bool = True) -> dict:
    with tempfile.TemporaryDirectory() as d:
        paths = write_bags(case, d, duration)
        t0 = time.time()
        _, j, _ = analyze_bags(paths, case.file_rig,
                               wall_stiffness=case.wall.stiffness if known_wall else None)
        j['analysis_s'] = time.time() - t0
    return j


COLUMNS = ('case', 'named', 'value error', 'confidence', 'indistinguishable', 'with it',
           'Kw error: nominal -> extended', 'took')


def cells(case, j) -> list[str]:
    """One row: the case, the cause named, its value's error (when the key is right), the
    confidence, the causes said alike, the second cause, the gain in Kw, the wall time."""
    value = j['parameters'].get('value')
    err = (f'{100 * (value - case.truth) / case.truth:+.1f} %' if value is not None
           and j['cause'] == f'rig.{case.key}' else '')
    g = j['gain']
    kw = (f'{100 * g["kw_error_nominal"]:.1f} -> {100 * g["kw_error_extended"]:.1f} %'
          if g['kw_error_nominal'] is not None else '')
    return [case.describe(), j['cause'], err, f'{j["confidence"]:.2f}',
            ', '.join(j.get('indistinguishable') or []),
            ', '.join(o['cause'] for o in j.get('others', [])), kw, f'{j["analysis_s"]:.1f} s']


def arguments() -> argparse.ArgumentParser:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument('--keys', default=','.join(KEYS))
    ap.add_argument('--duration', type=float, default=60.0)
    ap.add_argument('--seeds', type=int, default=1)
    ap.add_argument('--unknown-wall', action='store_true')
    return ap


def tabulate(args: argparse.Namespace, echo=print) -> list[tuple]:
    """The table: [(columns, rows, notes)]; ``echo`` is given each row as it is ready."""
    rig = load_rig()
    t_start = time.time()
    rows = []
    echo(' | '.join(COLUMNS))
    for seed in range(args.seeds):
        for key in args.keys.split(','):
            case = draw(100 + seed, rig, key)
            rows.append(cells(case, run_case(case, args.duration, not args.unknown_wall)))
            echo(' | '.join(rows[-1]))
    notes = [f'{args.duration:g} s recordings at Kvsa 200, 400, 800 (10 bit, 200 Hz, random '
             'motion, wall 1000 N/m' + (', its stiffness not given' if args.unknown_wall else
                                       ', given as --wall-stiffness') + '); value error: the '
             'value the data give against the true one where the right key is named; '
             f'indistinguishable: the causes said to explain the data alike. Wall time '
             f'{time.time() - t_start:.1f} s.']
    echo(notes[0])
    return [(list(COLUMNS), rows, notes)]


def main() -> None:
    tabulate(arguments().parse_args())


if __name__ == '__main__':
    main()
