"""The analysis workflow behind ``vss analyze``: read the bags, analyse, run the estimator
nominal vs extended, write the JSON (and the report)."""
from __future__ import annotations

import json
from pathlib import Path
import sys
import time

import numpy as np

from vss_ros.analysis.analyze import Analysis, analyze
from vss_ros.bag import read_recording
from vss_ros.effects import field_name
from vss_ros.estimator import EstimatorConfig
from vss_ros.pipeline import estimate
from vss_ros.rig import load_rig


def _params(parameters: dict) -> str:
    """``{'width': 0.00995}`` as ``width = 0.00995`` (SI units)."""
    return ', '.join(f'{k} = {v:.4g}' for k, v in parameters.items())

def extended_config(a: Analysis, base: EstimatorConfig | None = None) -> EstimatorConfig:
    """The estimator configuration that carries the named cause (and any second cause):
    the estimator's setting of a cause has the cause's field name (``effects.field_name``)."""
    cfg = base or EstimatorConfig()
    changes = {}
    for item in [{'cause': a.cause, 'parameters': a.parameters}, *a.others]:
        if item['parameters']:
            changes[field_name(item['cause'])] = float(next(iter(item['parameters'].values())))
    return cfg.replace(**changes)


def final_kw(datas, rig, cfg: EstimatorConfig) -> list[float]:
    """Kw at the end of each recording, and its time series for the report."""
    out = []
    for d in datas:
        res = estimate(rig, d.t, d.y, d.u_t, d.u, cfg)
        late = d.t - d.t[0] > 0.5 * (d.t[-1] - d.t[0])
        out.append(float(np.nanmean(res.kw[late])))
    return out


def simulated_kw(a: Analysis, datas, rig, cfg: EstimatorConfig) -> list[float]:
    """Kw the estimator finds on the nominal model's own simulation of each recording.

    The simulated output (measured q1, q2 through the nominal model, quantised like the
    encoder) replaces the measured r: where the measured data and the simulation part, the
    simulation is missing something.
    """
    out = []
    step = rig.r_resolution
    for d, sim in zip(datas, a.nominal.simulated):
        y = d.y.copy()
        ok = ~np.isnan(y[:, 0])
        y[ok, 0] = step * np.floor(sim[ok] / step + 0.5)
        res = estimate(rig, d.t, y, d.u_t, d.u, cfg)
        late = d.t - d.t[0] > 0.5 * (d.t[-1] - d.t[0])
        out.append(float(np.nanmean(res.kw[late])))
    return out


def summary_lines(a: Analysis, j: dict) -> list[str]:
    lines = []
    nom, ext = j['residual_rms']['nominal'], j['residual_rms']['extended']
    floor = j['noise_floor_rms']
    lines.append(f'what the simulation gets wrong: the nominal model misses the measured '
                 f'output by {nom:.3g} rad RMS ({nom / a.step:.2f} encoder steps; the encoder '
                 f'alone explains {floor:.3g} rad)')
    if a.kw_nominal:
        ks = ', '.join(f'{k:.0f} at Kvsa {kv:.0f}' for k, kv in zip(a.kw_nominal, a.kvsa))
        walls = a.wall_stiffness or []
        truth = (f' (truth {", ".join(f"{w:g}" for w in walls)})' if len(set(walls)) > 1
                 else f' (truth {walls[0]:g})' if walls else '')
        lines.append(f'  Kw estimated from the measurements: {ks} N/m{truth}')
    if a.kw_simulated:
        ks = ', '.join(f'{k:.0f}' for k in a.kw_simulated)
        lines.append(f'  Kw estimated from the nominal simulation of the same runs: {ks} N/m')
    params = ', '.join(f'{k} = {v:.4g}' for k, v in j['parameters'].items())
    if a.cause == 'none':
        lines.append(f'cause: none (confidence {a.confidence:.2f}): the nominal model '
                     'explains the data within the encoder noise')
    elif a.cause == 'unexplained':
        lines.append(f'cause: unexplained (confidence {a.confidence:.2f}): ' + '; '.join(a.notes))
    else:
        lines.append(f'cause: {a.cause} ({params}), confidence {a.confidence:.2f}')
        for o in a.others:
            lines.append(f'  and also: {o["cause"]} ({_params(o["parameters"])})')
    g = j['gain']
    lines.append(f'gain of the extended model: output residual {nom:.3g} -> {ext:.3g} rad '
                 f'({100 * g["residual_rms_reduction"]:.0f} % lower)')
    if g['kw_error_nominal'] is not None and a.cause not in ('none', 'unexplained'):
        ks = ', '.join(f'{k:.0f}' for k in a.kw_extended)
        lines.append(f'  Kw error {100 * g["kw_error_nominal"]:.1f} % -> '
                     f'{100 * g["kw_error_extended"]:.1f} % (extended estimator: {ks} N/m)')
    return lines


def analyze_bags(paths, rig, wall_stiffness=None, wall_damping=None,
                 check_rig: bool = True, groups: str = 'shared'):
    """Read, analyse, and run the estimator nominal vs extended: (Analysis, JSON dict, data).

    ``wall_stiffness``/``wall_damping``: one value or one per bag; ``groups``: which bags
    share a wall (``wall_groups``)."""
    t0 = time.time()
    datas = [read_recording(b, rig, check_rig=check_rig) for b in paths]
    kw_nominal = final_kw(datas, rig, EstimatorConfig())
    kw_start = ([max(k, 1.0) for k in kw_nominal] if np.all(np.isfinite(kw_nominal))
                else None)
    labels = wall_groups(groups, len(datas))
    known = np.atleast_1d(np.asarray(wall_stiffness if wall_stiffness is not None else [],
                                     dtype=np.float64))
    if labels is None and np.unique(known).size > 1:
        labels = [f'kw{k:g}' for k in known]       # known walls that differ: a group each
    a = analyze(datas, rig, wall_stiffness, wall_damping, kw_start=kw_start, groups=labels)
    if labels is None and len(datas) > 1 and a.cause == 'unexplained':
        # one wall does not fit. Walls that differ between the bags and a rig effect that
        # moves with Kvsa are confounded in the data (a wall per bag fitted an encoder
        # harmonic error to 1.04 x the floor, with Kw falling 3-fold from Kvsa 200 to 800):
        # only the user knows which spring was on; say what a wall per bag would give.
        b = analyze(datas, rig, wall_stiffness, wall_damping, kw_start=kw_start,
                    groups=wall_groups('per-bag', len(datas)))
        if b.cause != 'unexplained':
            walls = ', '.join(f'{w[0]:.0f}' for w in b.walls)
            a.notes.append(f'with a wall per bag (Kw {walls} N/m) the cause would be '
                           f'{b.cause} ({_params(b.parameters)}): if the bags are of '
                           'different walls, '
                           'say which with --wall-groups (or --wall-stiffness per bag)')
    a.kw_nominal = kw_nominal
    a.kw_simulated = simulated_kw(a, datas, rig, EstimatorConfig())
    a.kw_extended = (final_kw(datas, rig, extended_config(a))
                     if a.cause not in ('none', 'unexplained') else list(kw_nominal))
    j = a.to_json()
    j['wall_time_s'] = round(time.time() - t0, 2)
    return a, j, datas


def wall_groups(spec: str, n: int) -> list[str] | None:
    """``--wall-groups`` as labels: 'shared' (None), 'per-bag', or one label per bag."""
    if spec == 'shared':
        return None
    if spec == 'per-bag':
        return [f'bag{i}' for i in range(n)]
    labels = [x.strip() for x in spec.split(',')]
    if len(labels) != n or not all(labels):
        raise ValueError(f'--wall-groups {spec!r}: give shared, per-bag, or one label per bag '
                         f'({n} bags), e.g. soft,stiff,stiff')
    return labels


def run_analyze(args) -> int:
    rig = load_rig(args.rig)
    a, j, datas = analyze_bags(args.bags, rig, args.wall_stiffness, args.wall_damping,
                               check_rig=not args.ignore_rig_mismatch,
                               groups=args.wall_groups)
    if args.report:
        from vss_ros.analysis.report import write_report
        j['report'] = str(write_report(args.report, a, j, datas, rig,
                                       summary_lines(a, j)))
    Path(args.json).write_text(json.dumps(j, indent=2, default=float))
    for line in summary_lines(a, j):
        print(line)
    print(f'wrote {args.json}' + (f' and {j["report"]}' if args.report else '')
          + f' ({j["wall_time_s"]:.1f} s)', file=sys.stdout)
    return 0
