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
   left that the best candidate does not bring down to the floor; otherwise the best cause.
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
from scipy.optimize import least_squares

from vss_ros.bag import BagData
from vss_ros.effects import CATALOGUE, cause_spec, Effects, field_name, is_rig_cause, RIG_CAUSES
from vss_ros.model import P_DVSA, P_J, P_K, P_KB, P_L, P_LEVER
from vss_ros.output_model import output_response, plant_constants
from vss_ros.rig import Rig

CANDIDATES = (*CATALOGUE, *RIG_CAUSES)
PLACE = 'rig.wall_rest'   # the wall's place: fitted (per wall group) only by this candidate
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


# the physics vector's entry of each rig value a ``rig.<key>`` cause corrects
RIG_INDEX = {'rig.spring_stiffness': P_K, 'rig.pivot_travel': P_L, 'rig.output_inertia': P_J,
             'rig.output_damping': P_DVSA, 'rig.belt_stiffness': P_KB,
             'rig.lever_length': P_LEVER}
PLACE_SIGMAS = 3.0   # the wall's place is fitted within this many rig.wall_rest_std
FIT_TOL = 1e-5      # least squares' relative tolerances (cost and step)


def off_value(cause: str) -> float:
    """The value of a cause's parameter that switches the cause off (0, 1 or infinity;
    NaN for a rig value: it has no "off")."""
    if is_rig_cause(cause):
        return math.nan
    return float(getattr(Effects(), field_name(cause)))


def param_key(cause: str) -> str:
    """The parameter's key of a cause (``width``; ``value`` for a rig value)."""
    return cause_spec(cause).key


def _specs(rig: Rig, exps: list[Experiment]) -> dict[str, ParamSpec]:
    step = rig.r_resolution
    # largest total deflection seen, to place the saturation grid where it can act
    dmax = max(float(np.nanmax(np.abs(e.q2 - e.r))) for e in exps)
    specs = {
        'backlash': ParamSpec('width', 0.0, 0.2, tuple(step * f for f in (0.5, 1, 2, 4, 8))),
        'coulomb_friction': ParamSpec('torque', 0.0, 10.0, (0.05, 0.2, 0.5, 1.0, 2.0, 4.0)),
        'sensor_delay': ParamSpec('delay', 0.0, 0.2, (0.002, 0.005, 0.01, 0.02, 0.04, 0.08)),
        'belt_damping': ParamSpec('damping', 0.0, 500.0, (1.0, 5.0, 20.0, 50.0, 150.0)),
        'spring_saturation': ParamSpec('limit', 1e-4, max(dmax, 2e-4),
                                       tuple(dmax * f for f in (0.2, 0.35, 0.5, 0.65, 0.8,
                                                                0.95))),
        'hunt_crossley': ParamSpec('exponent', 1.0, 2.0, (1.1, 1.25, 1.5, 1.75, 2.0)),
    }
    # rig values: from half to twice the file's (the damping from 0 to 50 times); the pivot's
    # travel beyond the largest pivot position seen (the stiffness law needs q1 < l) and the
    # file's pivot limit (one wrong value, the others the file's: the corrected file must
    # hold q1_max < pivot_travel, docs/model.md §1.6)
    q1max = max(float(np.nanmax(e.q1)) for e in exps)
    for cause in RIG_CAUSES:
        if cause == PLACE:
            continue
        v = float(getattr(rig, cause[4:]))
        lo, hi, grid = 0.5 * v, 2.0 * v, (0.8 * v, 0.9 * v, 1.12 * v, 1.25 * v)
        if cause == 'rig.output_damping':
            lo, hi, grid = 0.0, 50.0 * v, (0.2 * v, 3.0 * v, 10.0 * v)
        elif cause == 'rig.output_inertia':
            lo, hi, grid = 0.2 * v, 5.0 * v, (0.7 * v, 1.4 * v, 2.0 * v)
        elif cause == 'rig.pivot_travel':
            lo = max(lo, 1.02 * q1max, 1.001 * rig.q1_max)
            grid = tuple(g for g in grid if g > lo)
        specs[cause] = ParamSpec('value', lo, hi, grid)
    # the wall's place: within PLACE_SIGMAS of the rig file's (its grid one place for all
    # groups, the least squares one per group)
    x0, sd = rig.wall_rest, rig.wall_rest_std
    specs[PLACE] = ParamSpec('value', x0 - PLACE_SIGMAS * sd, x0 + PLACE_SIGMAS * sd,
                             tuple(x0 + f * sd for f in (-1.0, -0.3, 0.3, 1.0)) if sd > 0
                             else ())
    return specs


@dataclass
class Fit:
    """A fitted model: its cause, parameters and residual statistics (steps^2 units).

    ``xw``: the wall's place of each wall group [m] (the rig file's when not fitted);
    ``failed``: why the fit did not run through (then its errors are infinite)."""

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
    xw: np.ndarray | None = None
    failed: str = ''

    @property
    def mix(self) -> dict:
        """Every cause of this model with its value."""
        base = {} if self.cause == 'none' or self.value is None else {self.cause: self.value}
        return {**base, **self.second}

    @property
    def parameters(self) -> dict:
        if self.cause == 'none' or self.value is None:
            return {}
        return {param_key(self.cause): float(self.value)}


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
        # the wall's place of each group: the rig file's, fitted (the ``rig.wall_rest``
        # candidate) within PLACE_SIGMAS of it under its prior N(wall_rest, wall_rest_std^2)
        self.fit_place = rig.wall_rest_std > 0.0
        self.xw_rig = np.full(self.ng, rig.wall_rest)
        self.xw_low = rig.wall_rest - PLACE_SIGMAS * rig.wall_rest_std
        self.xw_high = rig.wall_rest + PLACE_SIGMAS * rig.wall_rest_std
        # the prior's residual per sigma, in encoder steps: sqrt(floor x samples per
        # effective sample) (``set_prior_weight``), so that it weighs as the likelihood does
        self.prior_weight = math.sqrt(1.0 / 12.0)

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

    def set_prior_weight(self, residual: np.ndarray) -> None:
        """Weigh the place's prior against the data as the likelihood does: the residual's
        sum of squares over N samples counts as N / n_eff independent ones of the floor's
        variance, so one sigma of the prior is sqrt(floor N / n_eff) steps."""
        n = residual.size
        if n >= 10:
            self.prior_weight = math.sqrt(n / effective_samples(residual) / 12.0)

    def places_free(self, names) -> bool:
        """Whether a fit of these causes fits the wall's places (``rig.wall_rest``)."""
        return self.fit_place and PLACE in names

    def walls(self, kw, dw, xw=None) -> np.ndarray:
        """(groups, 3): Kw, Dw, place of each wall group from one value or one per group."""
        xw = self.xw_rig if xw is None else xw
        return np.column_stack([np.broadcast_to(np.asarray(v, dtype=np.float64), (self.ng,))
                                for v in (kw, dw, xw)])

    @staticmethod
    def effects(mix: dict) -> Effects:
        eff = Effects()
        for cause, value in mix.items():
            if not is_rig_cause(cause):
                eff = eff.with_effect(cause, value)
        return eff

    def constants(self, mix: dict) -> np.ndarray:
        """The physics vector with the mix's rig values in place of the rig file's."""
        p = self.p
        rig_values = [(RIG_INDEX[c], v) for c, v in mix.items() if c in RIG_INDEX]
        if rig_values:
            p = p.copy()
            for i, v in rig_values:
                p[i] = v
        return p

    def simulate(self, cause, value, kw, dw, xw=None) -> list[np.ndarray]:
        mix = {} if cause == 'none' or value is None else {cause: value}
        return self.simulate_mix(mix, kw, dw, xw)

    def simulate_mix(self, mix: dict, kw, dw, xw=None) -> list[np.ndarray]:
        if xw is None and PLACE in mix:
            xw = np.full(self.ng, float(mix[PLACE]))
        eff = self.effects(mix).array()
        p = self.constants(mix)
        if self.kw_known is not None and mix.get('hunt_crossley', 1.0) != 1.0:
            # a known stiffness of a nonlinear wall is its stiffness at the typical
            # penetration (else the exponent scales the known wall: a lever 20 % short was
            # fitted as a Hunt-Crossley wall of exponent 1.16)
            kw = self._hc_kw(kw, mix['hunt_crossley'])
        w = self.walls(kw, dw, xw)
        out = []
        for e, g in zip(self.exps, self.gid):
            r0 = e.r[np.flatnonzero(~np.isnan(e.r))[0]]
            out.append(output_response(e.q1, e.q2, r0, self.rig.ts, self.sub, p, eff,
                                       w[g].copy()))
        return out

    def mask(self, e: Experiment, which: str) -> np.ndarray:
        return e.train if which == 'train' else (e.use & ~e.train if which == 'test'
                                                 else e.use)

    def residuals(self, cause, value, kw, dw, which: str, xw=None) -> np.ndarray:
        mix = {} if cause == 'none' or value is None else {cause: value}
        return self.residuals_mix(mix, kw, dw, which, xw)

    def residuals_mix(self, mix: dict, kw, dw, which: str, xw=None) -> np.ndarray:
        sims = self.simulate_mix(mix, kw, dw, xw)
        parts = []
        for e, s in zip(self.exps, sims):
            m = self.mask(e, which)
            parts.append((e.r[m] - s[m]) / self.step)
        return np.concatenate(parts)

    def mse(self, mix: dict, kw, dw, which: str, xw=None) -> float:
        return float(np.mean(self.residuals_mix(mix, kw, dw, which, xw) ** 2))

    def fit(self, cause: str, specs: dict, kw0, dw0, xw0=None) -> Fit:
        """Fit one cause (or the nominal model, ``cause='none'``) with the wall on the fit
        blocks: a grid over the cause's parameter, then least squares from the best points.
        A fit that fails is returned as failed, with its reason, not raised: the other
        candidates still decide.
        """
        try:
            return self._fit(cause, specs, kw0, dw0, xw0)
        except Exception as exc:   # noqa: BLE001 - any numerical failure of one candidate
            return Fit(cause=cause, value=None, kw=np.asarray(kw0), dw=np.asarray(dw0),
                       mse_train=math.inf, mse_test=math.inf, xw=xw0,
                       failed=f'{type(exc).__name__}: {exc}'.splitlines()[0][:200])

    def _fit(self, cause, specs, kw0, dw0, xw0) -> Fit:
        starts = [({}, kw0)]
        if cause != 'none':
            scored = []
            for g in specs[cause].grid:
                kw = self._hc_kw(kw0, g) if (cause == 'hunt_crossley'
                                              and self.kw_known is None) else kw0
                xg = None if cause == PLACE else xw0
                scored.append((self.mse({cause: g}, kw, dw0, 'train', xg), ({cause: g}, kw)))
            scored.sort(key=lambda sc: sc[0])
            # refine the best grid point, and the second if it is nearly as good
            starts = [scored[0][1]]
            if len(scored) > 1 and scored[1][0] < 1.1 * scored[0][0]:
                starts.append(scored[1][1])
        best = None
        for mix0, kw in starts:
            xs = None if PLACE in mix0 else xw0
            mix, kw, dw, xw = self.fit_mix(mix0, specs, kw, dw0, 'train', xw0=xs)
            mse = self.mse(mix, kw, dw, 'train', xw)
            if not math.isfinite(mse):
                raise FloatingPointError('the simulated output is not finite')
            if best is None or mse < best[0]:
                best = (mse, mix, kw, dw, xw)
        mse, mix, kw, dw, xw = best
        off = off_value(cause) if cause in CATALOGUE else math.nan
        if math.isfinite(off) and mix.get(cause) != off:
            # an effect whose value the fit cannot tell from its "off" within the least
            # squares' tolerance is off (a friction torque of 1e-4 Nm left where the cost
            # stopped changing)
            mse_off = self.mse({cause: off}, kw, dw, 'train', xw)
            if mse_off <= mse * (1.0 + FIT_TOL):
                mse, mix = mse_off, {cause: off}
        return Fit(cause=cause, value=mix.get(cause), kw=kw, dw=dw, mse_train=mse,
                   mse_test=self.mse(mix, kw, dw, 'test', xw), xw=xw)

    def layout(self, names: list[str], specs: dict, kw, dw, xw):
        """The fit vector's start and bounds: the causes' values, then the unknown walls'
        Kw, Dw and places (one per group)."""
        w0 = self.walls(kw, dw, xw)
        theta0 = []
        lo, hi = [], []
        for n in self.values(names):
            lo.append(specs[n].low)
            hi.append(specs[n].high)
        if self.kw_known is None:
            theta0 += list(w0[:, 0])
            lo += [0.0] * self.ng
            hi += [1e7] * self.ng
        if self.dw_known is None:
            theta0 += list(w0[:, 1])
            lo += [0.0] * self.ng
            hi += [1e4] * self.ng
        if self.places_free(names):
            theta0 += list(w0[:, 2])
            lo += [self.xw_low] * self.ng
            hi += [self.xw_high] * self.ng
        return theta0, lo, hi

    @staticmethod
    def values(names) -> list[str]:
        """The causes with a value of their own in the fit vector (the place is the
        walls')."""
        return [n for n in names if n != PLACE]

    def split(self, names: list[str], theta):
        """Causes' values and walls (Kw, Dw, place per group) of a fit vector; the place's
        value (``rig.wall_rest``) is the mean of the groups' places."""
        own = self.values(names)
        mix = {n: float(v) for n, v in zip(own, theta)}
        i = len(own)
        kw, dw, xw = self.kw_known, self.dw_known, self.xw_rig
        if self.kw_known is None:
            kw, i = np.array(theta[i:i + self.ng], dtype=np.float64), i + self.ng
        if self.dw_known is None:
            dw, i = np.array(theta[i:i + self.ng], dtype=np.float64), i + self.ng
        if self.places_free(names):
            xw = np.array(theta[i:i + self.ng], dtype=np.float64)
        if PLACE in names:
            mix[PLACE] = float(np.mean(xw))
        return {n: mix[n] for n in names}, kw, dw, xw

    def prior(self, xw) -> np.ndarray:
        """The place's prior as residuals (``prior_weight`` steps per rig.wall_rest_std)."""
        return self.prior_weight * (np.asarray(xw) - self.xw_rig) / self.rig.wall_rest_std

    def fit_mix(self, mix0: dict, specs: dict, kw0, dw0, which: str,
                max_nfev: int = 30, xw0=None) -> tuple[dict, np.ndarray, np.ndarray, np.ndarray]:
        """Least-squares fit of several causes' values and the walls, from ``mix0``:
        (mix, Kw, Dw, place) of each wall group."""
        names = list(mix0)
        free = self.places_free(names)
        if PLACE in names and xw0 is None:
            xw0 = np.full(self.ng, float(mix0[PLACE]))
        wall0, lo, hi = self.layout(names, specs, kw0, dw0, xw0)
        theta0 = [mix0[n] for n in self.values(names)] + wall0

        def cost(theta):
            mix, kw, dw, xw = self.split(names, theta)
            res = self.residuals_mix(mix, kw, dw, which, xw)
            return np.concatenate([res, self.prior(xw)]) if free else res
        if not theta0:
            return self.split(names, theta0)
        lo, hi = np.array(lo, dtype=np.float64), np.array(hi, dtype=np.float64)
        theta0 = np.clip(np.asarray(theta0, dtype=np.float64), lo + 1e-12 * np.abs(lo),
                         hi - 1e-12 * np.abs(hi))
        theta0 = np.where(theta0 <= lo, lo + 1e-9 * (hi - lo), theta0)
        theta0 = np.where(theta0 >= hi, hi - 1e-9 * (hi - lo), theta0)
        kwargs = {}
        if self.ng > 1 and theta0.size > 2:
            # a wall's parameters act on its own recordings only: the finite-difference
            # Jacobian perturbs all groups' Kw (or Dw) at once, so per-recording walls cost
            # no more evaluations than one shared wall. Not below three parameters: scipy's
            # sparse (lsmr) path solves in a two-dimensional subspace that one parameter does
            # not have (IndexError in solve_trust_region_2d)
            kwargs['jac_sparsity'] = self._sparsity(len(self.values(names)), which, free)
        # tolerances: a relative change of the error of 1e-5 is far below what decides
        # between causes (a likelihood ratio of 6 at 3000 effective samples is 2e-3)
        sol = least_squares(cost, theta0, bounds=(lo, hi), x_scale='jac', diff_step=1e-3,
                            max_nfev=max_nfev, ftol=FIT_TOL, xtol=FIT_TOL, **kwargs)
        return self.split(names, sol.x)

    def _sparsity(self, n_causes: int, which: str, free: bool) -> np.ndarray:
        rows = []
        blocks = sum(v is None for v in (self.kw_known, self.dw_known)) + free
        width = n_causes + blocks * self.ng
        for e, g in zip(self.exps, self.gid):
            block = np.zeros((int(self.mask(e, which).sum()), width), dtype=bool)
            block[:, :n_causes] = True
            for b in range(blocks):
                block[:, n_causes + b * self.ng + g] = True
            rows.append(block)
        if free:   # the prior's residual of each group's place
            rows.append(np.zeros((self.ng, width), dtype=bool))
            rows[-1][:, width - self.ng:] = np.eye(self.ng, dtype=bool)
        return np.vstack(rows)

    def _hc_kw(self, kw_lin, n: float) -> np.ndarray:
        """Kw [N/m^n] of each group giving the linear wall's force at its typical
        penetration."""
        if not hasattr(self, '_typical'):
            L, xw0 = self.rig.lever_length, self.rig.wall_rest
            self._typical = np.empty(self.ng)
            for g in range(self.ng):
                d = np.concatenate([e.r[e.use] * L - xw0
                                    for e, gg in zip(self.exps, self.gid) if gg == g])
                self._typical[g] = float(np.median(d[d > 0])) if np.any(d > 0) else 0.01
        kw_lin = self.walls(kw_lin, 0.0)[:, 0]
        return kw_lin * self._typical ** (1.0 - n)

    def finish(self, fit: Fit) -> Fit:
        """Residuals and simulated output over all samples for the report."""
        sims = self.simulate_mix(fit.mix, fit.kw, fit.dw, fit.xw)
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


# what each cause acts through, and the recording that shows it best (docs/model.md §1.7)
EXPERIMENTS = {
    'backlash': 'slow, small reversals of q2 with the output free of the wall (a play is a '
                'dead band where the load changes sign)',
    'coulomb_friction': 'a slow motion with the output free of the wall (dry friction holds '
                        'the output still where a damper lets it creep)',
    'sensor_delay': 'a faster motion (2 to 3 Hz: a delay grows with the speed)',
    'belt_damping': 'a faster motion at the highest Kvsa against the stiff wall',
    'spring_saturation': 'larger deflections (a larger amplitude against the stiff wall)',
    'hunt_crossley': 'a shallow and a deep press on the wall (a nonlinear wall changes its '
                     'stiffness with the depth)',
    'rig.spring_stiffness': 'recordings over a wider Kvsa range (as low and as high as the '
                            'pivot allows: the spring constant scales the stiffness law, the '
                            'pivot travel bends it)',
    'rig.pivot_travel': 'recordings over a wider Kvsa range (as low and as high as the pivot '
                        'allows: the pivot travel bends the stiffness law, the spring '
                        'constant scales it)',
    'rig.belt_stiffness': "a recording at the highest Kvsa (the belt's share of the "
                          'compliance grows with Kvsa)',
    'rig.lever_length': 'a recording against a wall of known stiffness (--wall-stiffness), '
                        'or one with the output free of the wall (the lever acts only '
                        'through the wall)',
    'rig.output_inertia': "a faster motion with the output free of the wall (the inertia's "
                          'torque grows with the square of the frequency)',
    'rig.output_damping': 'a faster motion with the output free of the wall (the damping '
                          'grows with the speed)',
    PLACE: "a slow approach to the wall (the output stops following q2's free motion where "
           'the wall is)',
}
PAIR_EXPERIMENTS = {
    frozenset(('backlash', 'rig.belt_stiffness')):
        'slow, small reversals of q2 with the output free of the wall: a play leaves a dead '
        'band of its width where the load changes sign, a soft belt does not',
    frozenset(('rig.spring_stiffness', 'rig.pivot_travel')):
        EXPERIMENTS['rig.spring_stiffness'],
    **{frozenset((PLACE, c)): EXPERIMENTS[PLACE] + ', and free motions at several Kvsa (the '
       'spring, pivot and belt set the output without the wall; the lever acts only through '
       'it)' for c in ('rig.spring_stiffness', 'rig.pivot_travel', 'rig.belt_stiffness',
                       'rig.lever_length')},
    frozenset(('rig.output_inertia', 'rig.output_damping')):
        "a free motion at two speeds (the inertia's torque grows with the square of the "
        "frequency, the damping's with the frequency)",
}


def next_experiment(causes: list[str]) -> str:
    """What to record to tell ``causes`` apart ('' for one cause)."""
    if len(causes) < 2:
        return ''
    parts, covered = [], set()
    # the recordings that tell a pair apart, then each other cause's own (once each)
    for i, a in enumerate(causes):
        for b in causes[i + 1:]:
            text = PAIR_EXPERIMENTS.get(frozenset((a, b)))
            if text:
                covered |= {a, b}
                if text not in parts:
                    parts.append(text)
    for c in causes:
        text = EXPERIMENTS.get(c)
        if c not in covered and text and text not in parts:
            parts.append(text)
    return (f'cannot tell {" from ".join(causes)} on these recordings; record '
            + '; and '.join(parts))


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
    specs = _specs(rig, exps)
    address = scheduler_address(scheduler)
    pool = _Dask(address, workers) if address else None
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
            notes.append(f'two causes: {pair.cause} with {", ".join(pair.second)} '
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
            cause = best_fit.cause
            conf = best['score'] / (best['score'] + w[0] + sum(c['score'] for c in cands[1:]))
            conf = float(conf * min(1.0, (1.0 - left) / (1.0 - LEFT_FRACTION)))
            ext = best_fit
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
    own = model.values(names)
    walls, wlo, whi = model.layout(names, specs, fit.kw, fit.dw, fit.xw)
    theta = [fit.mix[n] for n in own] + walls
    lo = [specs[n].low for n in own] + wlo
    hi = [specs[n].high for n in own] + whi
    # difference steps: 1e-3 of the value, or of these for a value near 0
    small = [1e-2 * (specs[n].high - specs[n].low) for n in own]
    small += [1.0] * (model.ng if model.kw_known is None else 0)      # [N/m]
    small += [1e-2] * (model.ng if model.dw_known is None else 0)     # [N s/m]
    free = model.places_free(names)
    small += [1e-3] * (model.ng if free else 0)                       # [m]

    def residual(th):
        mix, kw, dw, xw = model.split(names, th)
        return model.residuals_mix(mix, kw, dw, 'all', xw)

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
    for k, n in enumerate(own):
        half = Z95 * math.sqrt(max(float(cov[k, k]), 0.0)) if info[k, k] > 0.0 else math.inf
        out[n] = (max(theta[k] - half, lo[k]), min(theta[k] + half, hi[k]))
    if free:   # the mean of the groups' places (the value of rig.wall_rest)
        k = len(theta) - model.ng
        var = float(np.sum(cov[k:, k:])) / model.ng ** 2
        half = Z95 * math.sqrt(max(var, 0.0)) if np.all(np.diag(info)[k:] > 0.0) else math.inf
        x = fit.mix[PLACE]
        out[PLACE] = (max(x - half, specs[PLACE].low), min(x + half, specs[PLACE].high))
    return {n: out[n] for n in names}


def run_job(model: OutputErrorModel, specs: dict, job: tuple) -> Fit:
    """One fit of the analysis (a task of ``fit_jobs``): ``('single', cause, kw, dw, xw)``,
    the candidate ``cause`` from the nominal walls; ``('pair', {a: va, b: vb}, main, kw, dw,
    xw)``, two causes together from a single cause's walls (``main`` the one that explains
    more alone). A fit that fails comes back as failed, with its reason."""
    kind, what, *rest = job
    if kind == 'single':
        return model.fit(what, specs, *rest)
    main, kw, dw, xw = rest
    try:
        mix, kw, dw, xw = model.fit_mix(dict(what), specs, kw, dw, 'train', xw0=xw)
        mse_train = model.mse(mix, kw, dw, 'train', xw)
        mse_test = model.mse(mix, kw, dw, 'test', xw)
        if not math.isfinite(mse_test):
            raise FloatingPointError('the simulated output is not finite')
    except Exception as exc:   # noqa: BLE001 - a failed pair is not a cause
        return Fit(cause=main, value=None, kw=kw, dw=dw, mse_train=math.inf,
                   mse_test=math.inf, xw=xw, failed=f'{type(exc).__name__}: {exc}'[:200])
    value = mix.pop(main)
    return Fit(cause=main, value=value, kw=kw, dw=dw, mse_train=mse_train, mse_test=mse_test,
               second=mix, xw=xw)


_POOL_STATE: dict = {}


def _pool_job(job: tuple) -> Fit:
    return run_job(_POOL_STATE['model'], _POOL_STATE['specs'], job)


def _shippable(model: OutputErrorModel) -> OutputErrorModel:
    """The model without the recordings' raw bag data (not needed by the fits)."""
    import copy
    m = copy.copy(model)
    m.exps = [copy.copy(e) for e in model.exps]
    for e in m.exps:
        e.data = None
    return m


def scheduler_address(scheduler: str | None) -> str | None:
    """The Dask scheduler the fits go to: ``scheduler``, else Dask's configured one
    (``scheduler-address``, e.g. ``DASK_SCHEDULER_ADDRESS``), else None (local processes)."""
    if scheduler:
        return scheduler
    try:
        import dask
    except ImportError:
        return None
    return dask.config.get('scheduler-address', None)


def local_cluster(workers: int | None = None):
    """A Dask cluster of worker processes on this machine, bound to 127.0.0.1 only (no
    dashboard): what ``--scheduler local`` starts."""
    import os

    from distributed import LocalCluster
    return LocalCluster(n_workers=workers or min(len(CANDIDATES), os.cpu_count() or 1),
                        threads_per_worker=1, processes=True, host='127.0.0.1',
                        dashboard_address=None)


class _Dask:
    """A Dask client for one analysis, the model shipped to the workers once."""

    def __init__(self, address: str, workers: int | None) -> None:
        from distributed import Client
        self.cluster = local_cluster(workers) if address == 'local' else None
        self.client = Client(self.cluster if self.cluster is not None else address)
        self.models: dict = {}

    def map(self, model, specs, jobs: list[tuple]) -> list[Fit]:
        if id(model) not in self.models:
            self.models[id(model)] = (model, self.client.scatter(_shippable(model),
                                                                 broadcast=True))
        m = self.models[id(model)][1]
        futures = [self.client.submit(run_job, m, specs, job, pure=False) for job in jobs]
        out = []
        for job, f in zip(jobs, futures):
            try:
                out.append(f.result())
            except Exception as exc:   # noqa: BLE001 - a lost task is a failed fit
                out.append(Fit(cause=job[1] if job[0] == 'single' else job[2], value=None,
                               kw=job[-3], dw=job[-2], mse_train=math.inf, mse_test=math.inf,
                               xw=job[-1], failed=f'{type(exc).__name__}: {exc}'[:200]))
        return out

    def close(self) -> None:
        self.client.close()
        if self.cluster is not None:
            self.cluster.close()


def fit_jobs(model, specs, jobs: list[tuple], workers: int | None = None,
             scheduler=None) -> list[Fit]:
    """Run the analysis's fits (``run_job``), in order: on a Dask cluster when ``scheduler``
    is one (a ``_Dask``), else in ``workers`` forked processes (default: the CPU count; 1:
    here). The fits are deterministic: the answer is the same wherever they run."""
    import multiprocessing as mp
    import os
    if isinstance(scheduler, _Dask):
        return scheduler.map(model, specs, jobs)
    workers = min(workers or os.cpu_count() or 1, len(jobs))
    if workers <= 1 or 'fork' not in mp.get_all_start_methods():
        return [run_job(model, specs, job) for job in jobs]
    _POOL_STATE.update(model=model, specs=specs)
    try:
        with mp.get_context('fork').Pool(workers) as pool:
            return pool.map(_pool_job, jobs, chunksize=1)
    finally:
        _POOL_STATE.clear()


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
               mse_test=fit.mse_test, second=mix, xw=xw)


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
