"""What the simulation gets wrong (docs/model.md §1.7): output error of the nominal model, the
cause from the catalogue, the extended model, and the gain.

Method
------
1. *Output error.* The measured q1, q2 of each recording drive the plant's output blocks
   (``vss_ros.output_model.output_response``: belt, play, spring, wall, friction, delay); the
   simulated reading is compared with the measured r, in encoder steps. Missing samples and
   the first second (start-up transient) are left out.
2. *Noise floor.* A correct model leaves only the encoder's quantisation, variance
   ``step^2 / 12``. The nominal model's residual variance over that floor is the discrepancy.
3. *Candidates.* Each catalogue cause adds its parameter to the model; it is fitted with the
   walls (Kw, Dw of each wall group: shared by the recordings of one group, one wall for
   all by default, or given) by least squares on interleaved 2 s blocks, then scored on the
   held-out blocks. The causes are the rig's, shared by all recordings. Held-out error
   guards against a flexible cause fitting noise; a likelihood ratio with an effective
   sample size (residuals are autocorrelated: quantisation errors persist for many samples)
   gives significance and weights (confidences).
4. *Decision.* ``none`` when no candidate improves the held-out error significantly and the
   nominal model sits at the noise floor; ``unexplained`` when a significant discrepancy is
   left that the best candidate does not bring down to the floor; otherwise the best cause.
   The thresholds are calibrated on clean recordings (``benchmarks/discrepancy.py``).
"""
from __future__ import annotations

from dataclasses import dataclass, field
import math

import numpy as np
from scipy.optimize import least_squares

from vss_ros.bag import BagData
from vss_ros.effects import CATALOGUE, Effects
from vss_ros.output_model import output_response, plant_constants
from vss_ros.rig import Rig

CANDIDATES = tuple(CATALOGUE)
BLOCK = 2.0          # [s] interleaved fit / held-out blocks
SETTLE = 1.0         # [s] start-up transient left out
SUBSTEP_10BIT = 1.25e-3  # [s] output-simulation step at 10 bit; finer for finer encoders

# decision thresholds (calibrated on clean recordings, see benchmarks/discrepancy.py)
MIN_GAIN = 0.04      # held-out MSE reduction a cause must bring
MIN_LR = 12.0        # likelihood-ratio statistic (effective samples) a cause must reach
FLOOR_RATIO = 1.30   # nominal MSE / quantisation floor below which the nominal model is fine
LEFT_FRACTION = 0.35  # excess left by the best cause above which the data are unexplained


@dataclass
class Experiment:
    """One recording prepared for the output-error fits."""

    name: str
    t: np.ndarray
    r: np.ndarray          # measured r [rad] (NaN: missing)
    q1: np.ndarray         # measured q1 [m], gaps held
    q2: np.ndarray         # measured q2 [rad], gaps held
    use: np.ndarray        # samples that enter the residual
    train: np.ndarray      # of those, the fit blocks
    kvsa: float            # median zero-deflection stiffness [Nm/rad]
    data: BagData | None = None


def _fill(x: np.ndarray) -> np.ndarray:
    out = x.copy()
    bad = np.isnan(out)
    if bad.any():
        idx = np.flatnonzero(~bad)
        out[bad] = np.interp(np.flatnonzero(bad), idx, out[idx])
    return out


def prepare(data: BagData, rig: Rig) -> Experiment:
    from vss_ros.model import zero_deflection_stiffness
    y = data.y
    t = data.t - data.t[0]
    use = ~np.isnan(y[:, 0]) & (t >= SETTLE)
    train = use & ((np.floor(t / BLOCK).astype(int) % 2) == 0)
    q1 = _fill(y[:, 1])
    k0 = zero_deflection_stiffness(float(np.median(q1)), rig.spring_stiffness,
                                   rig.pivot_travel)
    return Experiment(name=str(data.path), t=t, r=y[:, 0], q1=q1, q2=_fill(y[:, 2]), use=use,
                      train=train, kvsa=float(k0), data=data)


@dataclass(frozen=True)
class ParamSpec:
    key: str
    low: float
    high: float
    grid: tuple


def _specs(rig: Rig, exps: list[Experiment]) -> dict[str, ParamSpec]:
    step = rig.r_resolution
    # largest total deflection seen, to place the saturation grid where it can act
    dmax = max(float(np.nanmax(np.abs(e.q2 - e.r))) for e in exps)
    return {
        'backlash': ParamSpec('width', 0.0, 0.2, tuple(step * f for f in (0.5, 1, 2, 4, 8))),
        'coulomb_friction': ParamSpec('torque', 0.0, 10.0, (0.05, 0.2, 0.5, 1.0, 2.0, 4.0)),
        'sensor_delay': ParamSpec('delay', 0.0, 0.2, (0.002, 0.005, 0.01, 0.02, 0.04, 0.08)),
        'belt_damping': ParamSpec('damping', 0.0, 500.0, (1.0, 5.0, 20.0, 50.0, 150.0)),
        'spring_saturation': ParamSpec('limit', 1e-4, max(dmax, 2e-4),
                                       tuple(dmax * f for f in (0.2, 0.35, 0.5, 0.65, 0.8,
                                                                0.95))),
        'hunt_crossley': ParamSpec('exponent', 1.0, 2.0, (1.1, 1.25, 1.5, 1.75, 2.0)),
    }


@dataclass
class Fit:
    """A fitted model: its cause, parameters and residual statistics (steps^2 units)."""

    cause: str
    value: float | None
    kw: np.ndarray       # of each wall group [N/m]
    dw: np.ndarray       # [N s/m]
    mse_train: float
    mse_test: float
    mse_all: float = math.nan
    residuals: list = field(default_factory=list)
    simulated: list = field(default_factory=list)
    second: dict = field(default_factory=dict)   # further causes {name: value}

    @property
    def mix(self) -> dict:
        """Every cause of this model with its value."""
        base = {} if self.cause == 'none' or self.value is None else {self.cause: self.value}
        return {**base, **self.second}

    @property
    def parameters(self) -> dict:
        if self.cause == 'none' or self.value is None:
            return {}
        return {CATALOGUE[self.cause].key: float(self.value)}


class OutputErrorModel:
    """Output-error residuals of a set of experiments for a cause and its parameter."""

    def __init__(self, rig: Rig, exps: list[Experiment], wall_stiffness=None,
                 wall_damping=None, groups: list[str] | None = None) -> None:
        self.rig = rig
        self.exps = exps
        self.p = plant_constants(rig)
        # Verlet's error goes with dt^2: keep it a small fraction of an encoder step
        dt = SUBSTEP_10BIT * math.sqrt(rig.r_resolution / (2.0 * math.pi / 1024.0))
        self.sub = max(1, int(math.ceil(rig.ts / dt)))
        self.step = rig.r_resolution
        labels = list(groups) if groups is not None else ['wall'] * len(exps)
        if len(labels) != len(exps):
            raise ValueError(f'{len(labels)} wall groups for {len(exps)} recordings: give one '
                             'label per bag')
        self.group_names = list(dict.fromkeys(labels))
        self.gid = np.array([self.group_names.index(g) for g in labels])
        self.ng = len(self.group_names)
        self.kw_known = self.per_group(wall_stiffness, 'wall stiffness')
        self.dw_known = self.per_group(wall_damping, 'wall damping')

    def per_group(self, values, what: str) -> np.ndarray | None:
        """One value, or one per recording (equal within a wall group), as one per group."""
        if values is None:
            return None
        v = np.atleast_1d(np.asarray(values, dtype=np.float64))
        if v.size == 1:
            return np.full(self.ng, float(v[0]))
        if v.size != len(self.exps):
            raise ValueError(f'{v.size} values of the {what} for {len(self.exps)} recordings: '
                             'give one for all or one per bag')
        out = np.empty(self.ng)
        for g in range(self.ng):
            vals = v[self.gid == g]
            if np.ptp(vals) > 0.0:
                raise ValueError(f'the {what} differs within wall group '
                                 f'{self.group_names[g]!r}: {vals.tolist()}')
            out[g] = vals[0]
        return out

    def walls(self, kw, dw) -> np.ndarray:
        """(groups, 2): Kw, Dw of each wall group from one value or one per group."""
        return np.column_stack([np.broadcast_to(np.asarray(kw, dtype=np.float64), (self.ng,)),
                                np.broadcast_to(np.asarray(dw, dtype=np.float64), (self.ng,))])

    @staticmethod
    def effects(mix: dict) -> Effects:
        eff = Effects()
        for cause, value in mix.items():
            eff = eff.with_effect(cause, value)
        return eff

    def simulate(self, cause, value, kw, dw) -> list[np.ndarray]:
        mix = {} if cause == 'none' or value is None else {cause: value}
        return self.simulate_mix(mix, kw, dw)

    def simulate_mix(self, mix: dict, kw, dw) -> list[np.ndarray]:
        eff = self.effects(mix).array()
        w = self.walls(kw, dw)
        out = []
        for e, g in zip(self.exps, self.gid):
            wall = np.array([w[g, 0], w[g, 1], self.rig.wall_rest])
            r0 = e.r[np.flatnonzero(~np.isnan(e.r))[0]]
            out.append(output_response(e.q1, e.q2, r0, self.rig.ts, self.sub, self.p, eff, wall))
        return out

    def residuals(self, cause, value, kw, dw, which: str) -> np.ndarray:
        mix = {} if cause == 'none' or value is None else {cause: value}
        return self.residuals_mix(mix, kw, dw, which)

    def residuals_mix(self, mix: dict, kw, dw, which: str) -> np.ndarray:
        sims = self.simulate_mix(mix, kw, dw)
        parts = []
        for e, s in zip(self.exps, sims):
            mask = e.train if which == 'train' else (e.use & ~e.train if which == 'test'
                                                     else e.use)
            parts.append((e.r[mask] - s[mask]) / self.step)
        return np.concatenate(parts)

    def mse(self, mix: dict, kw: float, dw: float, which: str) -> float:
        return float(np.mean(self.residuals_mix(mix, kw, dw, which) ** 2))

    def fit(self, cause: str, specs: dict, kw0: float, dw0: float) -> Fit:
        """Fit one cause (or the nominal model, ``cause='none'``) with the wall on the fit
        blocks: a grid over the cause's parameter, then least squares from the best points.
        """
        starts = [({}, kw0)]
        if cause != 'none':
            scored = []
            for g in specs[cause].grid:
                kw = self._hc_kw(kw0, g) if (cause == 'hunt_crossley'
                                              and self.kw_known is None) else kw0
                scored.append((self.mse({cause: g}, kw, dw0, 'train'), ({cause: g}, kw)))
            scored.sort(key=lambda sc: sc[0])
            # refine the best grid point, and the second if it is nearly as good
            starts = [scored[0][1]]
            if len(scored) > 1 and scored[1][0] < 1.1 * scored[0][0]:
                starts.append(scored[1][1])
        best = None
        for mix0, kw in starts:
            mix, kw, dw = self.fit_mix(mix0, specs, kw, dw0, 'train')
            mse = self.mse(mix, kw, dw, 'train')
            if best is None or mse < best[0]:
                best = (mse, mix, kw, dw)
        mse, mix, kw, dw = best
        return Fit(cause=cause, value=mix.get(cause), kw=kw, dw=dw, mse_train=mse,
                   mse_test=self.mse(mix, kw, dw, 'test'))

    def fit_mix(self, mix0: dict, specs: dict, kw0: float, dw0: float, which: str,
                max_nfev: int = 30) -> tuple[dict, float, float]:
        """Least-squares fit of several causes' values and the wall, from ``mix0``."""
        names = list(mix0)
        ng = self.ng
        w0 = self.walls(kw0, dw0)
        theta0 = [mix0[n] for n in names]
        lo = [specs[n].low for n in names]
        hi = [specs[n].high for n in names]
        if self.kw_known is None:
            theta0 += list(w0[:, 0])
            lo += [0.0] * ng
            hi += [1e7] * ng
        if self.dw_known is None:
            theta0 += list(w0[:, 1])
            lo += [0.0] * ng
            hi += [1e4] * ng

        def split(theta):
            mix = {n: float(v) for n, v in zip(names, theta)}
            i = len(names)
            kw = self.kw_known if self.kw_known is not None else np.array(theta[i:i + ng])
            i += ng if self.kw_known is None else 0
            dw = self.dw_known if self.dw_known is not None else np.array(theta[i:i + ng])
            return mix, kw, dw

        def cost(theta):
            return self.residuals_mix(*split(theta), which)
        if not theta0:
            return split(theta0)
        theta0 = np.clip(theta0, np.array(lo) + 1e-12, np.array(hi) - 1e-12)
        kwargs = {}
        if ng > 1:
            # a wall's parameters act on its own recordings only: the finite-difference
            # Jacobian perturbs all groups' Kw (or Dw) at once, so per-recording walls cost
            # no more evaluations than one shared wall
            kwargs['jac_sparsity'] = self._sparsity(len(names), which)
        sol = least_squares(cost, theta0, bounds=(lo, hi), x_scale='jac', diff_step=1e-3,
                            max_nfev=max_nfev, **kwargs)
        return split(sol.x)

    def _sparsity(self, n_causes: int, which: str) -> np.ndarray:
        rows = []
        for e, g in zip(self.exps, self.gid):
            mask = e.train if which == 'train' else (e.use & ~e.train if which == 'test'
                                                     else e.use)
            block = np.zeros((int(mask.sum()), n_causes + 2 * self.ng), dtype=bool)
            block[:, :n_causes] = True
            col = n_causes
            if self.kw_known is None:
                block[:, col + g] = True
                col += self.ng
            if self.dw_known is None:
                block[:, col + g] = True
                col += self.ng
            rows.append(block[:, :col])
        return np.vstack(rows)

    def _hc_kw(self, kw_lin, n: float) -> np.ndarray:
        """Kw [N/m^n] of each group giving the linear wall's force at its typical
        penetration."""
        L, xw0 = self.rig.lever_length, self.rig.wall_rest
        kw_lin = self.walls(kw_lin, 0.0)[:, 0]
        out = np.empty(self.ng)
        for g in range(self.ng):
            d = np.concatenate([e.r[e.use] * L - xw0
                                for e, gg in zip(self.exps, self.gid) if gg == g])
            d = float(np.median(d[d > 0])) if np.any(d > 0) else 0.01
            out[g] = kw_lin[g] * d ** (1.0 - n)
        return out

    def finish(self, fit: Fit) -> Fit:
        """Residuals and simulated output over all samples for the report."""
        sims = self.simulate_mix(fit.mix, fit.kw, fit.dw)
        fit.simulated = sims
        fit.residuals = [e.r - s for e, s in zip(self.exps, sims)]
        allr = np.concatenate([(e.r - s)[e.use] / self.step for e, s in zip(self.exps, sims)])
        fit.mse_all = float(np.mean(allr ** 2))
        return fit


def effective_samples(res: np.ndarray) -> float:
    """Samples / (1 + 2 sum of autocorrelations up to the first negative one)."""
    x = res - res.mean()
    n = x.shape[0]
    if n < 10:
        return float(n)
    f = np.fft.rfft(x, 2 * n)
    ac = np.fft.irfft(f * np.conj(f))[:n]
    ac = ac / ac[0]
    neg = np.flatnonzero(ac[1:] <= 0.0)
    m = int(neg[0]) + 1 if neg.size else n
    tau = float(ac[1:m].sum())
    return n / (1.0 + 2.0 * max(tau, 0.0))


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
    step: float = math.nan
    exps: list = field(default_factory=list)
    notes: list = field(default_factory=list)
    intervals: dict = field(default_factory=dict)   # {cause: (low, high)}, 95 %

    def residual_rms(self, fit: Fit) -> float:
        return math.sqrt(fit.mse_all) * self.step

    def kw_error(self, kws: list) -> float | None:
        if self.wall_stiffness is None or not kws:
            return None
        return float(np.mean([abs(k - w) / w for k, w in zip(kws, self.wall_stiffness)]))

    def to_json(self) -> dict:
        nom, ext = self.residual_rms(self.nominal), self.residual_rms(self.extended)
        return {
            'cause': self.cause,
            'parameters': self.parameters,
            'confidence': round(float(self.confidence), 4),
            'residual_rms': {'nominal': nom, 'extended': ext},
            'gain': {'residual_rms_reduction': (1.0 - ext / nom) if nom > 0 else 0.0,
                     'kw_error_nominal': self.kw_error(self.kw_nominal),
                     'kw_error_extended': self.kw_error(self.kw_extended)},
            'candidates': [{'cause': c['fit'].cause, 'parameters': c['fit'].parameters,
                            'residual_rms': math.sqrt(c['fit'].mse_test) * self.step,
                            'score': round(float(c['score']), 4),
                            'heldout_mse_ratio': c['fit'].mse_test / self.floor,
                            'lr_statistic': c['lr']} for c in self.candidates],
            'others': self.others,
            'parameter_intervals': {c: {CATALOGUE[c].key: list(lh)}
                                    for c, lh in self.intervals.items()},
            'noise_floor_rms': math.sqrt(self.floor) * self.step,
            'nominal_heldout_mse_ratio': self.nominal.mse_test / self.floor,
            'effective_samples': self.n_eff,
            # one wall: numbers; walls that differ between recordings: one per recording
            'wall': ({'stiffness': self.walls[0][0], 'damping': self.walls[0][1]}
                     if len({tuple(w) for w in self.walls}) <= 1 else
                     {'stiffness': [w[0] for w in self.walls],
                      'damping': [w[1] for w in self.walls]}),
            'per_recording': [
                {'bag': e.name, 'kvsa': e.kvsa, 'kw_nominal': kn, 'kw_extended': ke,
                 'kw_simulated': ks, 'wall_stiffness': w[0], 'wall_damping': w[1]}
                for e, w, kn, ke, ks in zip(self.exps, self.walls, *(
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


def analyze(datas: list[BagData], rig: Rig, wall_stiffness=None, wall_damping=None,
            kw_start=None, second_cause: bool = True, workers: int | None = None,
            groups: list[str] | None = None) -> Analysis:
    """Name the cause of the discrepancy between the nominal model and the recordings.

    ``wall_stiffness``, ``wall_damping``: known, one value or one per recording (None:
    fitted). ``groups``: a wall label per recording, recordings of one label share a wall
    (None: one wall for all). ``kw_start``: start of the Kw fit, one value or one
    per recording (the median over a group's recordings is used).
    """
    exps = [prepare(d, rig) for d in datas]
    model = OutputErrorModel(rig, exps, wall_stiffness, wall_damping, groups)
    kw0, dw0 = _wall_start(model, len(exps), kw_start)
    floor = 1.0 / 12.0
    specs = _specs(rig, exps)
    nominal = model.fit('none', specs, kw0, dw0)
    fits = sorted(_fit_all(model, specs, nominal, workers), key=lambda f: f.mse_test)
    ratio_nom = nominal.mse_test / floor
    pair = None
    if second_cause and len(fits) > 1 and (
            1.0 - fits[0].mse_test / nominal.mse_test > MIN_GAIN or ratio_nom >= FLOOR_RATIO):
        pair = _best_pair(model, specs, fits)
    # effective sample size from the residuals of the model closest to the data: the
    # residual of a wrong model is dominated by a smooth, highly correlated error
    top = min([nominal, fits[0]] + ([pair] if pair else []), key=lambda f: f.mse_test)
    n_eff = effective_samples(model.residuals_mix(top.mix, top.kw, top.dw, 'test'))
    cands = []
    for fit in fits:
        lr = n_eff * math.log(nominal.mse_test / fit.mse_test) if fit.mse_test > 0 else 0.0
        cands.append({'fit': fit, 'lr': float(lr),
                      'gain': 1.0 - fit.mse_test / nominal.mse_test})
    w = _weights(nominal, cands, n_eff)
    best = cands[0]
    best_fit = best['fit']
    significant = best['lr'] > MIN_LR and best['gain'] > MIN_GAIN
    notes = []
    if pair is not None and pair.mse_test > 0:
        # two causes at once: a pair that beats the best single cause clearly on held-out
        # data (twice the single-cause thresholds) replaces it
        lr2 = n_eff * math.log(best_fit.mse_test / pair.mse_test)
        if lr2 > 2 * MIN_LR and 1.0 - pair.mse_test / best_fit.mse_test > 2 * MIN_GAIN:
            notes.append(f'two causes: {pair.cause} with {", ".join(pair.second)} '
                         f'(held-out error {pair.mse_test / floor:.2f} x the floor, '
                         f'single {best_fit.cause}: {best_fit.mse_test / floor:.2f} x)')
            best_fit = pair
            significant = True
    ratio_best = best_fit.mse_test / floor
    if not significant and ratio_nom < FLOOR_RATIO:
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
            cause = best_fit.cause
            conf = best['score'] / (best['score'] + w[0] + sum(c['score'] for c in cands[1:]))
            conf = float(conf * min(1.0, (1.0 - left) / (1.0 - LEFT_FRACTION)))
            ext = best_fit
    model.finish(nominal)
    found = {}
    if ext is not nominal:
        ext = _refit_all(model, specs, ext)
        model.finish(ext)
        if cause not in ('none', 'unexplained'):
            found = intervals(model, specs, ext)
    others = [] if cause in ('none', 'unexplained') else [
        {'cause': c, 'parameters': {CATALOGUE[c].key: float(v)}} for c, v in ext.second.items()]
    return Analysis(cause=cause, parameters=ext.parameters if cause not in
                    ('none', 'unexplained') else {}, confidence=conf, nominal=nominal,
                    extended=ext, candidates=cands, floor=floor, n_eff=n_eff, others=others,
                    kvsa=[e.kvsa for e in exps],
                    wall_stiffness=(None if model.kw_known is None
                                    else [float(model.kw_known[g]) for g in model.gid]),
                    walls=[(float(w[0]), float(w[1]))
                           for w in model.walls(ext.kw, ext.dw)[model.gid]],
                    step=rig.r_resolution, exps=exps, notes=notes, intervals=found)


Z95 = 1.96   # two-sided 95 % of a normal distribution


def intervals(model: OutputErrorModel, specs, fit: Fit) -> dict[str, tuple[float, float]]:
    """95 % intervals ``{cause: (low, high)}`` of the causes' values of a fit on all samples.

    Linearised: the Jacobian of the output residual (central differences) in the causes'
    values and the walls' fitted parameters (their uncertainty widens the causes'), the
    residual variance, and the effective sample size of the residual (its samples are not
    independent: a quantisation error persists for many samples). Clipped to the range a
    cause's value may take; a value the residual does not depend on gets its whole range.
    """
    names = list(fit.mix)
    theta = [fit.mix[n] for n in names]
    lo = [specs[n].low for n in names]
    hi = [specs[n].high for n in names]
    # difference steps: 1e-3 of the value, or of these for a value near 0
    small = [1e-2 * (specs[n].high - specs[n].low) for n in names]
    if model.kw_known is None:
        theta += list(fit.kw)
        lo += [0.0] * model.ng
        hi += [1e7] * model.ng
        small += [1.0] * model.ng      # [N/m]
    if model.dw_known is None:
        theta += list(fit.dw)
        lo += [0.0] * model.ng
        hi += [1e4] * model.ng
        small += [1e-2] * model.ng     # [N s/m]

    def residual(th):
        i = len(names)
        kw, dw = fit.kw, fit.dw
        if model.kw_known is None:
            kw, i = np.array(th[i:i + model.ng]), i + model.ng
        if model.dw_known is None:
            dw = np.array(th[i:i + model.ng])
        return model.residuals_mix(dict(zip(names, th)), kw, dw, 'all')

    r0 = residual(theta)
    jac = np.empty((r0.size, len(theta)))
    for k, v in enumerate(theta):
        h = 1e-3 * max(abs(v), small[k])
        up, down = list(theta), list(theta)
        up[k], down[k] = min(v + h, hi[k]), max(v - h, lo[k])
        jac[:, k] = (residual(up) - residual(down)) / (up[k] - down[k])
    info = jac.T @ jac
    cov = np.linalg.pinv(info) * float(np.mean(r0 ** 2)) * (r0.size / effective_samples(r0))
    out = {}
    for k, n in enumerate(names):
        half = Z95 * math.sqrt(max(float(cov[k, k]), 0.0)) if info[k, k] > 0.0 else math.inf
        out[n] = (max(theta[k] - half, lo[k]), min(theta[k] + half, hi[k]))
    return out


_POOL_STATE: dict = {}


def _fit_one(cause: str) -> Fit:
    st = _POOL_STATE
    return st['model'].fit(cause, st['specs'], st['kw'], st['dw'])


def _fit_all(model, specs, nominal: Fit, workers: int | None) -> list[Fit]:
    """Fit every candidate; in ``workers`` forked processes (default: the CPU count)."""
    import multiprocessing as mp
    import os
    _POOL_STATE.update(model=model, specs=specs, kw=nominal.kw, dw=nominal.dw)
    workers = workers or min(len(CANDIDATES), os.cpu_count() or 1)
    try:
        if workers > 1 and 'fork' in mp.get_all_start_methods():
            with mp.get_context('fork').Pool(workers) as pool:
                return pool.map(_fit_one, CANDIDATES, chunksize=1)
        return [_fit_one(c) for c in CANDIDATES]
    finally:
        _POOL_STATE.clear()


def _refit_all(model: OutputErrorModel, specs, fit: Fit) -> Fit:
    """Final parameters of the extended model from all samples (fit blocks and held-out)."""
    mix, kw, dw = model.fit_mix(fit.mix, specs, fit.kw, fit.dw, 'all', max_nfev=20)
    value = mix.pop(fit.cause)
    return Fit(cause=fit.cause, value=value, kw=kw, dw=dw, mse_train=fit.mse_train,
               mse_test=fit.mse_test, second=mix)


def _best_pair(model: OutputErrorModel, specs, fits: list[Fit]) -> Fit | None:
    """The best two-cause model among pairs of the three best single causes, each pair
    fitted from either cause's wall (a single cause's fit can sit in a local minimum with a
    wall far off: backlash with a sensor delay from the backlash fit's Dw 137 N s/m stayed
    at 2.3 x the floor, from the delay's wall it reached 1.03 x)."""
    top = fits[:3]
    best = None
    for i in range(len(top)):
        for j in range(i + 1, len(top)):
            a, b = top[i], top[j]
            # the main cause is the one that explains more on its own
            main = a.cause if a.mse_test <= b.mse_test else b.cause
            for start in (a, b):
                mix, kw, dw = model.fit_mix({a.cause: a.value, b.cause: b.value}, specs,
                                            start.kw, start.dw, 'train')
                mse_train = float(np.mean(model.residuals_mix(mix, kw, dw, 'train') ** 2))
                mse_test = float(np.mean(model.residuals_mix(mix, kw, dw, 'test') ** 2))
                if best is not None and mse_test >= best.mse_test:
                    continue
                value = mix.pop(main)
                best = Fit(cause=main, value=value, kw=kw, dw=dw, mse_train=mse_train,
                           mse_test=mse_test, second=mix)
    return best
