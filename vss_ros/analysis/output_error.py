"""The output-error model of the discrepancy analysis (docs/model.md §1.7): the measured
q1, q2 of each recording drive the plant's output blocks (belt, play, spring, wall, friction,
delay, ``vss_ros.output_model``); the simulated r is compared with the measured one, in
encoder steps, on interleaved fit and held-out blocks.

A cause (an effect of the catalogue, or a rig value ``rig.<key>``) is fitted with the walls
(Kw, Dw and, for ``rig.wall_rest``, the place of each wall group) by least squares;
``intervals`` gives its linearised 95 % interval with the residual's effective sample size.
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
SYSTEMATIC_WINDOW = 0.1  # [s] a residual's mean over this long is its systematic part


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
INPUT_DRAWS = 4     # dithered simulations behind a model's input-quantisation share
INPUT_SEED = 20071  # their fixed draws: the same for every candidate, wherever it runs


def off_value(cause: str) -> float:
    """The value of a cause's parameter that switches the cause off (0, 1 or infinity;
    NaN for a rig value: it has no "off")."""
    if is_rig_cause(cause):
        return math.nan
    return float(getattr(Effects(), field_name(cause)))


def param_key(cause: str) -> str:
    """The parameter's key of a cause (``width``; ``value`` for a rig value)."""
    return cause_spec(cause).key


def param_specs(rig: Rig, exps: list[Experiment]) -> dict[str, ParamSpec]:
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
    mse_test: float      # held-out, net of the input quantisation (``score``)
    mse_all: float = math.nan
    residuals: list = field(default_factory=list)
    simulated: list = field(default_factory=list)
    second: dict = field(default_factory=dict)   # further causes {name: value}
    xw: np.ndarray | None = None
    failed: str = ''
    input_share: float = 0.0   # the input quantisation's share taken off mse_test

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
        # a further quantisation error of the motor encoders, uniform over one step, per
        # draw and recording (``input_noise``)
        rng = np.random.default_rng(INPUT_SEED)
        self.dither = [[(rng.uniform(-0.5, 0.5, e.q1.size) * rig.q1_resolution,
                         rng.uniform(-0.5, 0.5, e.q2.size) * rig.q2_resolution)
                        for e in exps] for _ in range(INPUT_DRAWS)]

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

    def simulate_mix(self, mix: dict, kw, dw, xw=None, dither=None) -> list[np.ndarray]:
        """The simulated readings of each recording [rad]; ``dither``: (dq1, dq2) per
        recording added to the measured motor positions."""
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
        for i, (e, g) in enumerate(zip(self.exps, self.gid)):
            r0 = e.r[np.flatnonzero(~np.isnan(e.r))[0]]
            q1, q2 = e.q1, e.q2
            if dither is not None:
                q1, q2 = q1 + dither[i][0], q2 + dither[i][1]
            out.append(output_response(q1, q2, r0, self.rig.ts, self.sub, p, eff,
                                       w[g].copy()))
        return out

    def mask(self, e: Experiment, which: str) -> np.ndarray:
        return e.train if which == 'train' else (e.use & ~e.train if which == 'test'
                                                 else e.use)

    def residuals(self, cause, value, kw, dw, which: str, xw=None) -> np.ndarray:
        mix = {} if cause == 'none' or value is None else {cause: value}
        return self.residuals_mix(mix, kw, dw, which, xw)

    def residuals_mix(self, mix: dict, kw, dw, which: str, xw=None,
                      sims: list | None = None) -> np.ndarray:
        """Measured minus simulated readings [steps] of the ``which`` samples (``sims``:
        the simulated readings, when simulated already)."""
        sims = self.simulate_mix(mix, kw, dw, xw) if sims is None else sims
        parts = []
        for e, s in zip(self.exps, sims):
            m = self.mask(e, which)
            parts.append((e.r[m] - s[m]) / self.step)
        return np.concatenate(parts)

    def mse(self, mix: dict, kw, dw, which: str, xw=None) -> float:
        return float(np.mean(self.residuals_mix(mix, kw, dw, which, xw) ** 2))

    def input_noise(self, mix: dict, kw, dw, xw=None, which: str = 'test',
                    base: list | None = None) -> float:
        """Mean square [steps^2] that the motor encoders' quantisation adds to this model's
        residual: the model's output with q1, q2 dithered by a further error of their own
        distribution (uniform over one step), minus without (``base``: that output, when
        simulated already), over fixed draws.

        The measured inputs carry that error already, so the residual of a right model is
        the floor plus this share. The output's lightly damped mode amplifies it (about 5 %
        of the floor at 14 bit), and a cause that damps the mode (belt damping) lowers it
        without explaining anything: an errors-in-variables bias (Soderstrom, Automatica 43,
        2007). Candidates are scored net of it (``score``).
        """
        base = self.simulate_mix(mix, kw, dw, xw) if base is None else base
        total, count = 0.0, 0
        for dithered in self._dithered(mix, kw, dw, xw):
            for e, s0, s1 in zip(self.exps, base, dithered):
                m = self.mask(e, which)
                total += float(np.sum(((s1[m] - s0[m]) / self.step) ** 2))
                count += int(m.sum())
        return total / max(count, 1)

    def score(self, mix: dict, kw, dw, xw=None) -> tuple[float, float]:
        """(held-out mean square error net of the input quantisation's share, that share)
        [steps^2] (``input_noise``): what the model leaves beyond the sensors' noise, plus
        the floor."""
        sims = self.simulate_mix(mix, kw, dw, xw)
        raw = float(np.mean(self.residuals_mix(mix, kw, dw, 'test', xw, sims) ** 2))
        share = self.input_noise(mix, kw, dw, xw, base=sims)
        return raw - share, share

    def systematic(self, fit: Fit) -> tuple[float, float]:
        """(power [steps^2], z) of the fit's held-out residual that persists over
        ``SYSTEMATIC_WINDOW``, beyond what the sensors' quantisation alone leaves there.

        The residual's mean square over windows (its slow part) is compared with the same of
        the residual the model would leave if it were right: its own output with q1, q2
        dithered (``input_noise``'s draws) read by an encoder of the measured r's grid,
        minus its output. A right model leaves a few % of the floor (the fit's own error);
        a model that mimics an uncatalogued error leaves a slow, repeatable part (residual
        analysis as model validation: Ljung, System Identification, 2nd ed., 1999, §16.6).
        ``z``: the excess in standard errors of the windows' mean square (chi-square with
        one degree per window).
        """
        sims = self.simulate_mix(fit.mix, fit.kw, fit.dw, fit.xw)
        m = max(1, int(round(SYSTEMATIC_WINDOW / self.rig.ts)))
        runs = [np.split(idx, np.flatnonzero(np.diff(idx) > 1) + 1)
                for idx in (np.flatnonzero(self.mask(e, 'test')) for e in self.exps)]
        obs, windows = _window_power(runs, [(e.r - s) / self.step
                                            for e, s in zip(self.exps, sims)], m)
        grids = [self._grid(e) for e in self.exps]
        null = 0.0
        for dithered in self._dithered(fit.mix, fit.kw, fit.dw, fit.xw):
            reads = [np.round(s1 / self.step - g) + g - s0 / self.step
                     for s0, s1, g in zip(sims, dithered, grids)]
            null += _window_power(runs, reads, m)[0] / len(self.dither)
        if windows == 0 or null <= 0.0:
            return 0.0, 0.0
        return obs - null, (obs / null - 1.0) / math.sqrt(2.0 / windows)

    def _grid(self, e: Experiment) -> float:
        """The measured r's quantisation grid offset, in steps (0 for an encoder reading
        whole steps)."""
        x = e.r[e.use] / self.step
        return float(np.median(x - np.round(x))) if x.size else 0.0

    def _dithered(self, mix: dict, kw, dw, xw=None):
        """The model's output for each fixed dither of q1, q2 (``self.dither``), one draw at
        a time."""
        for dither in self.dither:
            yield self.simulate_mix(mix, kw, dw, xw, dither)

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
        mse_test, share = self.score(mix, kw, dw, xw)
        return Fit(cause=cause, value=mix.get(cause), kw=kw, dw=dw, mse_train=mse,
                   mse_test=mse_test, xw=xw, input_share=share)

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


def _window_power(runs: list[list[np.ndarray]], residuals: list[np.ndarray],
                  m: int) -> tuple[float, int]:
    """Mean square of the residuals' means over ``m`` samples within each run of
    consecutive samples (``runs``: their indices, per recording), and the number of
    windows."""
    total, count = 0.0, 0
    for rec_runs, res in zip(runs, residuals):
        for run in rec_runs:
            k = run.size // m
            if k:
                means = res[run[:k * m]].reshape(k, m).mean(axis=1)
                total += float(np.sum(means ** 2))
                count += k
    return total / max(count, 1), count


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

