"""What the simulation gets wrong (docs/model.md §1.7): output error of the nominal model, the
cause from the catalogue or the rig file, the extended model, and the gain. This module
decides; the model and its fits are ``output_error``, where they run ``jobs``, what to record
next ``experiments``.

Method
------
1. *Output error.* The measured q1, q2 of each recording drive the plant's output blocks
   (``vss_ros.output_model.output_response``: belt, play, spring, wall, friction, delay); the
   simulated reading is compared with the measured r, in encoder steps. Missing samples and
   the first second (start-up transient) are left out.
2. *Noise floor.* A correct model leaves only the encoder's quantisation, variance
   ``step^2 / 12``. The nominal model's residual variance over that floor is the discrepancy.
3. *Candidates.* Each catalogue cause adds its parameter to the model, each rig value the
   output depends on (``rig.<key>``) replaces the rig file's; it is fitted with the walls
   (Kw, Dw of each wall group: shared by the recordings of one group, one wall for all by
   default, or given) at the rig file's place; the place itself is the ``rig.wall_rest``
   candidate (a place per group within ``PLACE_SIGMAS`` times ``rig.wall_rest_std`` of the
   rig file's, under that prior; docs/model.md §1.7) by least squares on interleaved 2 s
   blocks, then
   scored on the held-out blocks. The causes are the rig's, shared by all recordings.
   Held-out error guards against a flexible cause fitting noise; a likelihood ratio with an
   effective sample size (residuals are autocorrelated: quantisation errors persist for many
   samples) gives significance and weights (confidences). A fit that fails is reported
   failed, with its reason; the others decide.
4. *Decision.* ``none`` when no candidate improves the held-out error significantly and the
   nominal model sits at the noise floor; ``unexplained`` when a significant discrepancy is
   left that the best candidate does not bring down to the floor, or when what it leaves is
   slow and repeatable (``OutputErrorModel.systematic``); otherwise the best cause.
   The thresholds are calibrated on clean recordings (``benchmarks/discrepancy.py``).
5. *Identifiability.* The causes whose held-out likelihood is within ``IND_LR`` of the
   chosen one's explain the data as well: they are listed (``indistinguishable``), share
   the confidence, and the recording that would tell them apart is named
   (``next_experiment``); the correlation of the changes two fitted causes make to the
   output (a finite-difference Fisher-information correlation) is given beside.
"""
from __future__ import annotations

from dataclasses import dataclass, field
import math

import numpy as np

from vss_ros.analysis.experiments import next_experiment
from vss_ros.analysis.jobs import DaskPool, fit_jobs, scheduler_address
from vss_ros.analysis.output_error import (
    CANDIDATES,
    effective_samples,
    Fit,
    intervals,
    off_value,
    OutputErrorModel,
    param_key,
    param_specs,
    PLACE,
    prepare,
    SYSTEMATIC_WINDOW,
)
from vss_ros.bag import BagData
from vss_ros.effects import is_rig_cause
from vss_ros.rig import Rig

# decision thresholds (calibrated on clean recordings, see benchmarks/discrepancy.py)
MIN_GAIN = 0.04      # held-out MSE reduction a cause must bring
MIN_LR = 12.0        # likelihood-ratio statistic (effective samples) a cause must reach
FLOOR_RATIO = 1.30   # nominal MSE / quantisation floor below which the nominal model is fine
LEFT_FRACTION = 0.35  # excess left by the best cause above which the data are unexplained
INPUT_NOTE = 0.01    # input quantisation's share of the floor from which a note says it
SYSTEMATIC = 0.10    # slow residual (x the floor) beyond which a cause does not explain the data
SYSTEMATIC_Z = 5.0   # ... when that far beyond the quantisation's (standard errors)


@dataclass
class Analysis:
    """Result of ``analyze`` (the JSON the README's vss analyze section shows is ``to_json``)."""

    cause: str
    parameters: dict
    confidence: float
    nominal: Fit
    extended: Fit
    candidates: list
    floor: float                 # quantisation floor [steps^2]
    n_eff: float
    others: list = field(default_factory=list)
    kw_nominal: list = field(default_factory=list)
    kw_extended: list = field(default_factory=list)
    kw_simulated: list = field(default_factory=list)
    kvsa: list = field(default_factory=list)
    wall_stiffness: list | None = None    # known Kw of each recording [N/m]
    walls: list = field(default_factory=list)   # fitted (Kw, Dw) of each recording
    places: list = field(default_factory=list)  # the wall's place of each recording [m]
    step: float = math.nan
    exps: list = field(default_factory=list)
    notes: list = field(default_factory=list)
    intervals: dict = field(default_factory=dict)   # {cause: (low, high)}, 95 %
    indistinguishable: list = field(default_factory=list)
    next_experiment: str = ''
    rival: Fit | None = None     # the closest rival of the chosen cause (for the report)
    correlations: dict = field(default_factory=dict)   # {rival: correlation with the cause}
    failed: dict = field(default_factory=dict)         # {cause: why its fit failed}

    def residual_rms(self, fit: Fit) -> float:
        return math.sqrt(fit.mse_all) * self.step

    def kw_error(self, kws: list) -> float | None:
        if self.wall_stiffness is None or not kws:
            return None
        return float(np.mean([abs(k - w) / w for k, w in zip(kws, self.wall_stiffness)]))

    def _candidate(self, c: dict) -> dict:
        fit = c['fit']
        if fit.failed:
            return {'cause': fit.cause, 'parameters': {}, 'residual_rms': None,
                    'score': 0.0, 'heldout_mse_ratio': None, 'lr_statistic': None,
                    'failed': fit.failed}
        return {'cause': fit.cause, 'parameters': fit.parameters,
                'residual_rms': math.sqrt(fit.mse_test) * self.step,
                'score': round(float(c['score']), 4),
                'heldout_mse_ratio': fit.mse_test / self.floor, 'lr_statistic': c['lr']}

    def to_json(self) -> dict:
        nom, ext = self.residual_rms(self.nominal), self.residual_rms(self.extended)
        one_wall = len({(*w, x) for w, x in zip(self.walls, self.places)}) <= 1
        return {
            'cause': self.cause,
            'parameters': self.parameters,
            'confidence': round(float(self.confidence), 4),
            'residual_rms': {'nominal': nom, 'extended': ext},
            'gain': {'residual_rms_reduction': (1.0 - ext / nom) if nom > 0 else 0.0,
                     'kw_error_nominal': self.kw_error(self.kw_nominal),
                     'kw_error_extended': self.kw_error(self.kw_extended)},
            'candidates': [self._candidate(c) for c in self.candidates],
            'others': self.others,
            'indistinguishable': self.indistinguishable,
            'next_experiment': self.next_experiment,
            'correlations': {k: round(v, 4) for k, v in self.correlations.items()},
            'parameter_intervals': {c: {param_key(c): list(lh)}
                                    for c, lh in self.intervals.items()},
            'noise_floor_rms': math.sqrt(self.floor) * self.step,
            'nominal_heldout_mse_ratio': self.nominal.mse_test / self.floor,
            'effective_samples': self.n_eff,
            # one wall: numbers; walls that differ between recordings: one per recording
            'wall': ({'stiffness': self.walls[0][0], 'damping': self.walls[0][1],
                      'rest': self.places[0]} if one_wall else
                     {'stiffness': [w[0] for w in self.walls],
                      'damping': [w[1] for w in self.walls], 'rest': list(self.places)}),
            'per_recording': [
                {'bag': e.name, 'kvsa': e.kvsa, 'kw_nominal': kn, 'kw_extended': ke,
                 'kw_simulated': ks, 'wall_stiffness': w[0], 'wall_damping': w[1],
                 'wall_rest': x}
                for e, w, x, kn, ke, ks in zip(self.exps, self.walls, self.places, *(
                    v or [None] * len(self.exps) for v in (
                        self.kw_nominal, self.kw_extended, self.kw_simulated)))],
            'notes': self.notes,
        }


def _wall_start(model, n: int, kw_start) -> tuple[np.ndarray, np.ndarray]:
    """The wall fit's start, Kw [N/m] and Dw [N s/m] per wall group: the known values, else
    ``kw_start`` (one or one per recording; the median over a group) and 2 N s/m."""
    if model.kw_known is not None:
        kw0 = model.kw_known
    else:
        ks = np.broadcast_to(np.asarray(kw_start if kw_start is not None else 1000.0,
                                        dtype=np.float64), (n,))
        kw0 = np.array([float(np.median(ks[model.gid == g])) for g in range(model.ng)])
    dw0 = model.dw_known if model.dw_known is not None else np.full(model.ng, 2.0)
    return kw0, dw0


def _weights(nominal, cands: list[dict], n_eff: float) -> np.ndarray:
    """The candidates' weights (nominal first): held-out likelihood with the effective
    sample size, a BIC parameter penalty; each candidate's ``score`` is set to its own."""
    logw = [-0.5 * n_eff * math.log(nominal.mse_test)]
    logw += [-0.5 * n_eff * math.log(c['fit'].mse_test) - 0.5 * math.log(max(n_eff, 2.0))
             for c in cands]
    logw = np.array(logw)
    w = np.exp(logw - logw.max())
    w /= w.sum()
    for c, wc in zip(cands, w[1:]):
        c['score'] = float(wc)
    return w


class AnalysisError(ValueError):
    """Recordings the analysis cannot fit at all (the nominal model's fit failed)."""





IND_LR = 6.0   # held-out likelihood ratio below which two causes explain the data alike


def _correlation(model: OutputErrorModel, nominal: Fit, a: Fit, b: Fit) -> float:
    """Correlation of the changes two fitted causes make to the simulated output (over all
    samples): a finite-difference form of their Fisher information's correlation; near 1
    the recordings cannot tell them apart whatever the noise."""
    base = np.concatenate(model.simulate_mix(nominal.mix, nominal.kw, nominal.dw, nominal.xw))
    da = np.concatenate(model.simulate_mix(a.mix, a.kw, a.dw, a.xw)) - base
    db = np.concatenate(model.simulate_mix(b.mix, b.kw, b.dw, b.xw)) - base
    den = float(np.linalg.norm(da) * np.linalg.norm(db))
    return float(da @ db / den) if den > 0.0 else 0.0


def analyze(datas: list[BagData], rig: Rig, wall_stiffness=None, wall_damping=None,
            kw_start=None, second_cause: bool = True, workers: int | None = None,
            groups: list[str] | None = None, scheduler: str | None = None,
            kw_off: bool = False) -> Analysis:
    """Name the cause of the discrepancy between the nominal model and the recordings.

    ``wall_stiffness``, ``wall_damping``: known, one value or one per recording (None:
    fitted). ``groups``: a wall label per recording, recordings of one label share a wall
    (None: one wall for all). ``kw_start``: start of the Kw fit, one value or one
    per recording (the median over a group's recordings is used). ``workers``,
    ``scheduler``: where the candidates are fitted (``_fit_all``). ``kw_off``: the
    estimator's Kw with the rig file misses the known wall (``workflow.kw_disagrees``): the
    nominal model is then not taken as fine at the floor, and a cause needs the likelihood
    ratio alone (its output gain is bounded by the floor).
    """
    exps = [prepare(d, rig) for d in datas]
    model = OutputErrorModel(rig, exps, wall_stiffness, wall_damping, groups)
    kw0, dw0 = _wall_start(model, len(exps), kw_start)
    floor = 1.0 / 12.0
    specs = param_specs(rig, exps)
    address = scheduler_address(scheduler)
    pool = DaskPool(address, workers) if address else None
    try:
        return _analyze(model, exps, rig, specs, kw0, dw0, floor, second_cause, workers,
                        pool, kw_off)
    finally:
        if pool is not None:
            pool.close()


def _analyze(model, exps, rig, specs, kw0, dw0, floor, second_cause, workers,
             pool, kw_off=False) -> Analysis:
    nominal = model.fit('none', specs, kw0, dw0)
    if nominal.failed:
        raise AnalysisError(f'the nominal model cannot be fitted to these recordings '
                            f'({nominal.failed})')
    model.set_prior_weight(model.residuals_mix(nominal.mix, nominal.kw, nominal.dw, 'train',
                                               nominal.xw))
    fits = sorted(_fit_all(model, specs, nominal, workers, pool), key=lambda f: f.mse_test)
    failed = {f.cause: f.failed for f in fits if f.failed}
    good = [f for f in fits if not f.failed]
    ratio_nom = nominal.mse_test / floor
    pair = None
    if second_cause and len(good) > 1 and (
            1.0 - good[0].mse_test / nominal.mse_test > MIN_GAIN or ratio_nom >= FLOOR_RATIO):
        pair = _best_pair(model, specs, good, workers, pool)
    # effective sample size from the residuals of the model closest to the data: the
    # residual of a wrong model is dominated by a smooth, highly correlated error
    top = min([nominal, *good[:1]] + ([pair] if pair else []), key=lambda f: f.mse_test)
    n_eff = effective_samples(model.residuals_mix(top.mix, top.kw, top.dw, 'test', top.xw))
    cands = []
    for fit in fits:
        lr = (n_eff * math.log(nominal.mse_test / fit.mse_test)
              if 0.0 < fit.mse_test < math.inf else (0.0 if fit.mse_test == 0 else -math.inf))
        cands.append({'fit': fit, 'lr': float(lr) if math.isfinite(lr) else None,
                      'gain': 1.0 - fit.mse_test / nominal.mse_test,
                      'bound': at_bound(model, specs, fit)})
    # a value at the end of its range is not found (the data want it beyond what the cause
    # may take): the admissible candidates decide, those at a bound follow them
    cands.sort(key=lambda c: c['bound'])
    w = _weights(nominal, cands, n_eff)
    notes = [f'the fit of {c} failed ({why}); the other causes decide'
             for c, why in failed.items()]
    share = nominal.input_share / floor
    if share >= INPUT_NOTE:
        notes.append(f'the quantisation of the motor encoders, driving the model, adds '
                     f'{share:.3f} x the floor to its residual; every held-out error here is '
                     'net of it')
    if not good:
        notes.append('every candidate fit failed: the nominal model alone is reported')
        model.finish(nominal)
        return _result('unexplained', 0.0, nominal, nominal, cands, floor, n_eff, [], model,
                       exps, rig, notes, {}, failed=failed)
    best = cands[0]
    best_fit = best['fit']
    significant = _significant(best, kw_off)
    if pair is not None and pair.mse_test > 0:
        # two causes at once: a pair that beats the best single cause clearly on held-out
        # data (twice the single-cause thresholds) replaces it
        lr2 = n_eff * math.log(best_fit.mse_test / pair.mse_test)
        if lr2 > 2 * MIN_LR and 1.0 - pair.mse_test / best_fit.mse_test > 2 * MIN_GAIN:
            notes.append(f'two causes: {_mix_name(pair)} '
                         f'(held-out error {pair.mse_test / floor:.2f} x the floor, '
                         f'single {best_fit.cause}: {best_fit.mse_test / floor:.2f} x)')
            best_fit = pair
            significant = True
    ratio_best = best_fit.mse_test / floor
    if not significant and ratio_nom < FLOOR_RATIO and not kw_off:
        # how far from the thresholds: no cause close to a useful gain, nominal near floor
        conf = (min(1.0, max(0.0, 1.0 - best['gain'] / MIN_GAIN))
                * min(1.0, max(0.0, (FLOOR_RATIO - ratio_nom) / (FLOOR_RATIO - 1.0))))
        cause, ext = 'none', nominal
        notes.append(f'the nominal model leaves {ratio_nom:.2f} x the quantisation floor; '
                     f'no cause improves the held-out error significantly')
    else:
        left = (ratio_best - 1.0) / max(ratio_nom - 1.0, 1e-12)
        if ratio_best > FLOOR_RATIO and left > LEFT_FRACTION:
            cause = 'unexplained'
            conf = float(min(1.0, left))
            ext = best_fit
            notes.append(f'nominal error {ratio_nom:.2f} x the floor; the best candidate '
                         f'({best_fit.cause}) leaves {ratio_best:.2f} x, '
                         f'{100 * left:.0f} % of the excess: no catalogued cause explains it')
        elif not significant:
            cause, conf, ext = 'unexplained', 0.5, best_fit
            notes.append(f'nominal error {ratio_nom:.2f} x the floor, but no candidate '
                         'improves the held-out error significantly')
        else:
            cause, ext = best_fit.cause, best_fit
            conf = best['score'] / (best['score'] + w[0] + sum(c['score'] for c in cands[1:]))
            conf = float(conf * min(1.0, (1.0 - left) / (1.0 - LEFT_FRACTION)))
            slow, z = model.systematic(best_fit)
            if slow > SYSTEMATIC * floor and z > SYSTEMATIC_Z:
                # near the floor in all, but what it leaves is slow and repeatable: the
                # candidate mimics an error it does not have (an eccentric output encoder
                # fitted by a spring constant with a Hunt-Crossley wall to 1.19 x the floor)
                cause, conf = 'unexplained', float(min(1.0, slow / floor / (2 * SYSTEMATIC)))
                notes.append(f'the best candidate ({_mix_name(best_fit)}) brings the held-out '
                             f'error to {ratio_best:.2f} x the floor, but leaves a slow error '
                             f'of {slow / floor:.2f} x the floor over '
                             f'{SYSTEMATIC_WINDOW:g} s windows ({z:.0f} standard errors beyond '
                             "the quantisation's): no catalogued cause explains it")
    model.finish(nominal)
    rival, similar, corr = None, [], {}
    if cause not in ('none', 'unexplained'):
        if ext is best['fit'] and places_contact(model, cause):
            # the wall's place is a nuisance known within its prior: named only when no
            # other cause explains the data as well (it is then among the alternatives)
            other = next((c for c in cands[1:] if _significant(c, kw_off)
                          and not c['fit'].failed
                          and not places_contact(model, c['fit'].cause)
                          and n_eff * math.log(c['fit'].mse_test / best_fit.mse_test)
                          < IND_LR), None)
            if other is not None:
                best, cause, ext = other, other['fit'].cause, other['fit']
                left = (ext.mse_test / floor - 1.0) / max(ratio_nom - 1.0, 1e-12)
                conf = best['score'] / (w[0] + sum(c['score'] for c in cands))
                conf = float(conf * min(1.0, (1.0 - left) / (1.0 - LEFT_FRACTION)))
        single = best['fit']
        # the causes that explain the data as well as the chosen one: significant on their
        # own and within IND_LR of its held-out likelihood
        for c in cands:
            f = c['fit']
            if c is best:
                continue
            if f.failed or not _significant(c, kw_off):
                continue
            if rival is None:
                rival = f
            d_lr = n_eff * math.log(f.mse_test / single.mse_test)
            if d_lr < 3.0 * IND_LR:
                corr[f.cause] = _correlation(model, nominal, single, f)
            if d_lr < IND_LR:
                similar.append(f.cause)
        if similar:
            similar = [single.cause, *similar]
            mse = {c['fit'].cause: c['fit'].mse_test for c in cands}
            shares = np.array([math.exp(-0.5 * n_eff * math.log(mse[s] / single.mse_test))
                               for s in similar])
            conf = float(min(conf, shares[0] / shares.sum()))
            notes.append(next_experiment(similar) + ' (held-out error, x the floor: '
                         + ', '.join(f'{s} {mse[s] / floor:.3f}' for s in similar) + ')')
        for s, r in corr.items():
            if r > 0.9 and s not in similar:
                notes.append(f'{s} changes the output much as {single.cause} does '
                             f'(correlation {r:.2f}) but explains the data less well')
        if rival is not None:
            rival = _refit_all(model, specs, rival)
            model.finish(rival)
    found = {}
    if ext is not nominal:
        ext = _refit_all(model, specs, ext)
        model.finish(ext)
        if cause not in ('none', 'unexplained'):
            found = intervals(model, specs, ext)
    others = [] if cause in ('none', 'unexplained') else [
        {'cause': c, 'parameters': {param_key(c): float(v)}} for c, v in ext.second.items()]
    return _result(cause, conf, nominal, ext, cands, floor, n_eff, others, model, exps, rig,
                   notes, found, indistinguishable=similar,
                   next_experiment=next_experiment(similar), rival=rival, correlations=corr,
                   failed=failed)


def _mix_name(fit: Fit) -> str:
    """The causes of a fit, the main one first (``belt_damping with backlash``)."""
    return ' with '.join([fit.cause, *fit.second])


def _significant(c: dict, lr_only: bool = False) -> bool:
    """A candidate that improves on the nominal model significantly, its value inside its
    range (``lr_only``: the likelihood ratio alone, no least gain)."""
    return ((c['lr'] or 0.0) > MIN_LR and (lr_only or c['gain'] > MIN_GAIN)
            and not c.get('bound'))


BOUND_TOL = 1e-6   # of a value's range: this close to an end is at the end


def at_bound(model: OutputErrorModel, specs: dict, fit: Fit) -> bool:
    """Whether a value of the fit (a cause's, or a wall group's place) sits at an end of its
    range that does not switch the cause off (a lever at half the file's, a saturation limit
    at its smallest): the fit wants the value beyond what the cause may take."""
    if fit.failed:
        return False
    for cause, v in fit.mix.items():
        spec = specs[cause]
        tol = BOUND_TOL * (spec.high - spec.low)
        values = (np.atleast_1d(fit.xw) if cause == PLACE and fit.xw is not None
                  else np.array([v]))
        off = off_value(cause)
        for x in values:
            if (x <= spec.low + tol or x >= spec.high - tol) and not (
                    abs(x - off) <= tol or (math.isinf(off) and x >= spec.high - tol)):
                return True
    return False


def places_contact(model: OutputErrorModel, cause: str) -> bool:
    """A cause that only moves where the wall is touched: the wall's place, and the lever
    when the wall's stiffness is fitted (its torque is then Kw L^2 (r - xw0 / L) + Dw L^2 r':
    Kw and Dw take L^2, the contact angle xw0 / L is left, as a place would move it)."""
    return cause == PLACE or (cause == 'rig.lever_length' and model.kw_known is None)


def _result(cause, conf, nominal, ext, cands, floor, n_eff, others, model, exps, rig, notes,
            found, **more) -> Analysis:
    places = ext.xw if ext.xw is not None else model.xw_rig
    return Analysis(cause=cause, parameters=ext.parameters if cause not in
                    ('none', 'unexplained') else {}, confidence=conf, nominal=nominal,
                    extended=ext, candidates=cands, floor=floor, n_eff=n_eff, others=others,
                    kvsa=[e.kvsa for e in exps],
                    wall_stiffness=(None if model.kw_known is None
                                    else [float(model.kw_known[g]) for g in model.gid]),
                    walls=[(float(w[0]), float(w[1]))
                           for w in model.walls(ext.kw, ext.dw)[model.gid]],
                    places=[float(np.broadcast_to(places, (model.ng,))[g]) for g in model.gid],
                    step=rig.r_resolution, exps=exps, notes=notes, intervals=found, **more)


def _fit_all(model, specs, nominal: Fit, workers: int | None, scheduler=None) -> list[Fit]:
    """Fit every candidate from the nominal model's walls (``fit_jobs``)."""
    return fit_jobs(model, specs, [('single', c, nominal.kw, nominal.dw, nominal.xw)
                                   for c in CANDIDATES if c != PLACE or model.fit_place],
                    workers, scheduler)


def _refit_all(model: OutputErrorModel, specs, fit: Fit) -> Fit:
    """Final parameters of the extended model from all samples (fit blocks and held-out)."""
    mix, kw, dw, xw = model.fit_mix(fit.mix, specs, fit.kw, fit.dw, 'all', max_nfev=20,
                                    xw0=fit.xw)
    value = mix.pop(fit.cause)
    return Fit(cause=fit.cause, value=value, kw=kw, dw=dw, mse_train=fit.mse_train,
               mse_test=fit.mse_test, second=mix, xw=xw, input_share=fit.input_share)


def _best_pair(model: OutputErrorModel, specs, fits: list[Fit], workers=None,
               scheduler=None) -> Fit | None:
    """The best two-cause model among pairs of the three best single causes and the three
    best effects (rig values outnumber the effects and one can mimic part of an effect: a
    pivot travel took a spring saturation's place, crowding out the delay beside a play), each
    pair
    fitted from either cause's wall (a single cause's fit can sit in a local minimum with a
    wall far off: backlash with a sensor delay from the backlash fit's Dw 137 N s/m stayed
    at 2.3 x the floor, from the delay's wall it reached 1.03 x). A pair whose fit fails
    is left out."""
    effects = [f for f in fits if not is_rig_cause(f.cause)][:3]
    top = fits[:3] + [f for f in effects if f not in fits[:3]]
    jobs = []
    for i in range(len(top)):
        for j in range(i + 1, len(top)):
            a, b = top[i], top[j]
            # the main cause is the one that explains more on its own; beside another
            # cause the wall's place is the second (a nuisance of the wall's model: what
            # the model lacks is the other)
            main = a.cause if a.mse_test <= b.mse_test else b.cause
            if PLACE in (a.cause, b.cause):
                main = b.cause if a.cause == PLACE else a.cause
            for start in (a, b):
                jobs.append(('pair', ((a.cause, a.value), (b.cause, b.value)), main,
                             start.kw, start.dw, start.xw))
    best = None
    for fit in fit_jobs(model, specs, jobs, workers, scheduler):
        if not fit.failed and not at_bound(model, specs, fit) and (
                best is None or fit.mse_test < best.mse_test):
            best = fit
    return best
