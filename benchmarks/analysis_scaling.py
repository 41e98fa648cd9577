"""How the analysis time grows with the recordings and the Dask workers.

Run: ``python -m benchmarks.analysis_scaling [--counts 3,12,48] [--workers 1,2]
[--duration S]``. The recordings are sets of three (Kvsa 200, 400, 800; a backlash hidden,
a random motion each set), one wall for all; each count is analysed (``analyze``: the
nominal fit, the candidates and the pairs, no estimator runs) on a local Dask cluster of
that many worker processes bound to 127.0.0.1, and in this process alone for reference.
Prints the wall time of each and checks the answer is the same everywhere.
"""
from __future__ import annotations

import argparse
from dataclasses import replace
import tempfile
import time

from vss_ros.analysis.analyze import analyze
from vss_ros.analysis.jobs import local_cluster
from vss_ros.bag import read_recording
from vss_ros.profiles import Profile
from vss_ros.rig import load_rig
from vss_ros_sim.hidden import draw, write_bags


def recordings(rig, count: int, duration: float, directory: str) -> list:
    datas = []
    for s in range(-(-count // 3)):
        case = draw(7001, rig, cause='backlash')
        case = replace(case, profile=Profile(kind='random', frequency=0.7, seed=100 + s))
        for p in write_bags(case, rig, f'{directory}/set{s}', duration):
            datas.append(read_recording(p, rig))
    return datas[:count]


def arguments() -> argparse.ArgumentParser:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument('--counts', default='3,12,48')
    ap.add_argument('--workers', default='1,2')
    ap.add_argument('--duration', type=float, default=20.0)
    return ap


def tabulate(args: argparse.Namespace, echo=print) -> list[tuple]:
    """The table: [(columns, rows, notes)]; ``echo`` is given each row as it is ready."""
    rig = load_rig()
    workers = [int(w) for w in args.workers.split(',')]
    columns = ['recordings', 'here [s]'] + [f'Dask, {w} worker{"s" * (w > 1)} [s]'
                                            for w in workers] + ['same answer']
    echo(' | '.join(columns))
    rows = []
    with tempfile.TemporaryDirectory() as d:
        for n in (int(c) for c in args.counts.split(',')):
            datas = recordings(rig, n, args.duration, f'{d}/n{n}')
            t0 = time.time()
            ref = analyze(datas, rig, workers=1).to_json()
            times = [time.time() - t0]
            same = True
            for w in workers:
                cluster = local_cluster(w)
                try:
                    t0 = time.time()
                    j = analyze(datas, rig, scheduler=cluster.scheduler_address).to_json()
                    times.append(time.time() - t0)
                finally:
                    cluster.close()
                same &= (j['cause'], j['parameters']) == (ref['cause'], ref['parameters'])
            rows.append([str(n)] + [f'{t:.1f}' for t in times] + ['yes' if same else 'NO'])
            echo(' | '.join(rows[-1]))
    notes = [f'{args.duration:g} s recordings in sets of three (Kvsa 200, 400, 800, a backlash '
             'hidden); the fits only (nominal, candidates, pairs), in this process and on a '
             'local Dask cluster of that many worker processes bound to 127.0.0.1.']
    echo(notes[0])
    return [(columns, rows, notes)]


def main() -> None:
    tabulate(arguments().parse_args())


if __name__ == '__main__':
    main()
