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
from vss_ros.effects import cause_spec, field_name, is_rig_cause
from vss_ros.estimator import EstimatorConfig
from vss_ros.estimator.layout import State
from vss_ros.pipeline import estimate
from vss_ros.rig import load_rig, Rig, write_rig


def _params(parameters: dict) -> str:
    """``{'width': 0.00995}`` as ``width = 0.00995`` (SI units)."""
    return ', '.join(f'{k} = {v:.4g}' for k, v in parameters.items())

def _named(a: Analysis) -> list[tuple[str, float]]:
    """The named causes (the main one, then the others) with their values."""
    return [(item['cause'], float(next(iter(item['parameters'].values()))))
            for item in [{'cause': a.cause, 'parameters': a.parameters}, *a.others]
            if item['parameters']]


def extended_config(a: Analysis, base: EstimatorConfig | None = None) -> EstimatorConfig:
    """The estimator configuration that carries the named effects (the main and any second
    cause): the estimator's setting of a cause has the cause's field name
    (``effects.field_name``); a rig value goes to the rig (``extended_rig``)."""
    cfg = base or EstimatorConfig()
    changes = {field_name(c): v for c, v in _named(a) if not is_rig_cause(c)}
    return cfg.replace(**changes)


def extended_rig(a: Analysis, rig: Rig) -> Rig:
    """The rig file corrected by the named rig values (``rig.<key>`` causes)."""
    changes = {c[4:]: v for c, v in _named(a) if is_rig_cause(c)}
    return rig.replace(**changes) if changes else rig


def cause_text(cause: str, value: float, interval, rig: Rig) -> str:
    """``rig.belt_stiffness: 626 Nm/rad [600, 652], the rig file says 894.9`` for a rig
    value, ``backlash (width = 0.0099)`` for an effect."""
    if not is_rig_cause(cause):
        return f'{cause} ({_params({cause_spec(cause).key: value})})'
    unit = cause_spec(cause).unit
    span = (f' [{interval[0]:.4g}, {interval[1]:.4g}]' if interval is not None
            and all(np.isfinite(interval)) else '')
    return (f'{cause}: {value:.4g} {unit}{span}, the rig file says '
            f'{getattr(rig, cause[4:]):.4g}')


def final_kw(datas, rig, cfg: EstimatorConfig, sd: bool = False):
    """Kw [N/m] over the second half of each recording; ``sd``: also the filter's sd of Kw
    at the end of each, as (means, sds)."""
    out, sds = [], []
    for d in datas:
        res = estimate(rig, d.t, d.y, d.u_t, d.u, cfg)
        late = d.t - d.t[0] > 0.5 * (d.t[-1] - d.t[0])
        out.append(float(np.nanmean(res.kw[late])))
        sds.append(float(np.sqrt(res.var[-1, State.KW])))
    return (out, sds) if sd else out


PLACE_HELD = 1e-6   # [m] the extended estimator's wall place: held where the model has it


def extended_kw(a: Analysis, datas, rig: Rig) -> list[float]:
    """Kw [N/m] of the estimator running the extended model as the analysis fitted it: the
    named effects and rig values, and the wall's place of each recording where the model has
    it, held there (a width of ``PLACE_HELD``, no random walk). Not learnt again nor tested:
    a cause and the place can trade off on the data (a play and a wall place both shift the
    torque in contact), and the analysis has already decided between them."""
    cfg = extended_config(a).replace(wall_rest_std=PLACE_HELD, wall_rest_noise=0.0)
    ext = extended_rig(a, rig)
    return [final_kw([d], ext.replace(wall_rest=x), cfg)[0] for d, x in zip(datas, a.places)]


def kw_disagrees(kws, sds, wall_stiffness, n: int) -> bool:
    """Whether the estimator's Kw with the rig file misses a known wall stiffness: the sum
    over the (independent) recordings of ((Kw - known) / sd)^2 beyond chi-square's 95 %
    quantile with one degree of freedom a recording. The known wall is then evidence that
    the nominal model is wrong even where its output error sits at the encoder's floor."""
    from scipy.stats import chi2
    if wall_stiffness is None:
        return False
    known = np.broadcast_to(np.asarray(wall_stiffness, dtype=np.float64), (n,))
    z = (np.asarray(kws) - known) / np.asarray(sds)
    ok = np.isfinite(z)
    return bool(ok.any() and float(np.sum(z[ok] ** 2)) > float(chi2.ppf(0.95, int(ok.sum()))))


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


def summary_lines(a: Analysis, j: dict, rig: Rig | None = None) -> list[str]:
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
    elif is_rig_cause(a.cause) and rig is not None:
        text = cause_text(a.cause, a.extended.value, a.intervals.get(a.cause), rig)
        lines.append(f'cause: {text}, confidence {a.confidence:.2f}')
    else:
        lines.append(f'cause: {a.cause} ({params}), confidence {a.confidence:.2f}')
    if a.cause not in ('none', 'unexplained'):
        for o in a.others:
            v = float(next(iter(o['parameters'].values())))
            lines.append('  and also: ' + (cause_text(o['cause'], v, a.intervals.get(o['cause']),
                                                      rig) if rig is not None else
                                           f'{o["cause"]} ({_params(o["parameters"])})'))
    if a.indistinguishable:
        fits = {c['fit'].cause: c['fit'] for c in a.candidates}
        for s in a.indistinguishable:
            if s != a.cause and s in fits and fits[s].value is not None:
                lines.append('  explained as well by: ' + (
                    cause_text(s, fits[s].value, None, rig) if rig is not None
                    else f'{s} ({_params(fits[s].parameters)})'))
        lines.append(f'  {a.next_experiment}')
    if a.failed:
        lines.append('  failed fits (left out): ' + '; '.join(
            f'{c}: {why}' for c, why in a.failed.items()))
    g = j['gain']
    lines.append(f'gain of the extended model: output residual {nom:.3g} -> {ext:.3g} rad '
                 f'({100 * g["residual_rms_reduction"]:.0f} % lower)')
    if g['kw_error_nominal'] is not None and a.cause not in ('none', 'unexplained'):
        ks = ', '.join(f'{k:.0f}' for k in a.kw_extended)
        lines.append(f'  Kw error {100 * g["kw_error_nominal"]:.1f} % -> '
                     f'{100 * g["kw_error_extended"]:.1f} % (extended estimator: {ks} N/m)')
    return lines


def analyze_bags(paths, rig, wall_stiffness=None, wall_damping=None,
                 check_rig: bool = True, groups: str = 'shared', workers: int | None = None,
                 scheduler: str | None = None):
    """Read, analyse, and run the estimator nominal vs extended: (Analysis, JSON dict, data).

    ``wall_stiffness``/``wall_damping``: one value or one per bag; ``groups``: which bags
    share a wall (``wall_groups``); ``workers``, ``scheduler``: where the candidates are
    fitted (``analyze._fit_all``)."""
    t0 = time.time()
    datas = [read_recording(b, rig, check_rig=check_rig) for b in paths]
    kw_nominal, kw_sd = final_kw(datas, rig, EstimatorConfig(), sd=True)
    kw_start = ([max(k, 1.0) for k in kw_nominal] if np.all(np.isfinite(kw_nominal))
                else None)
    labels = wall_groups(groups, len(datas))
    known = np.atleast_1d(np.asarray(wall_stiffness if wall_stiffness is not None else [],
                                     dtype=np.float64))
    if labels is None and np.unique(known).size > 1:
        labels = [f'kw{k:g}' for k in known]       # known walls that differ: a group each
    more = {'workers': workers, 'scheduler': scheduler,
            'kw_off': kw_disagrees(kw_nominal, kw_sd, wall_stiffness, len(datas))}
    a = analyze(datas, rig, wall_stiffness, wall_damping, kw_start=kw_start, groups=labels,
                **more)
    if labels is None and len(datas) > 1 and a.cause == 'unexplained':
        # one wall does not fit. Walls that differ between the bags and a rig effect that
        # moves with Kvsa are confounded in the data (a wall per bag fitted an encoder
        # harmonic error to 1.04 x the floor, with Kw falling 3-fold from Kvsa 200 to 800):
        # only the user knows which spring was on; say what a wall per bag would give.
        b = analyze(datas, rig, wall_stiffness, wall_damping, kw_start=kw_start,
                    groups=wall_groups('per-bag', len(datas)), **more)
        if b.cause != 'unexplained':
            walls = ', '.join(f'{w[0]:.0f}' for w in b.walls)
            a.notes.append(f'with a wall per bag (Kw {walls} N/m) the cause would be '
                           f'{b.cause} ({_params(b.parameters)}): if the bags are of '
                           'different walls, '
                           'say which with --wall-groups (or --wall-stiffness per bag)')
    a.kw_nominal = kw_nominal
    a.kw_simulated = simulated_kw(a, datas, rig, EstimatorConfig())
    a.kw_extended = (extended_kw(a, datas, rig) if a.cause not in ('none', 'unexplained')
                     else list(kw_nominal))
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
                               groups=args.wall_groups, workers=getattr(args, 'workers', None),
                               scheduler=getattr(args, 'scheduler', None))
    if getattr(args, 'write_rig', None):
        write_rig(extended_rig(a, rig), args.write_rig)
        j['rig_written'] = str(args.write_rig)
    if args.report:
        from vss_ros.analysis.report import write_report
        j['report'] = str(write_report(args.report, a, j, datas, rig,
                                       summary_lines(a, j, rig)))
    Path(args.json).write_text(json.dumps(j, indent=2, default=float))
    for line in summary_lines(a, j, rig):
        print(line)
    if j.get('rig_written'):
        print(f'wrote the corrected rig file {j["rig_written"]}')
    print(f'wrote {args.json}' + (f' and {j["report"]}' if args.report else '')
          + f' ({j["wall_time_s"]:.1f} s)', file=sys.stdout)
    return 0
