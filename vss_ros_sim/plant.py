"""Closed-loop plant simulation of the rig (docs/model.md §1): drives, belt, spring, output, wall.

Mechanics are integrated with a fine step (``substeps`` per sample, symplectic Euler with
an implicit stick-slip friction update); sensors are sampled and quantised at the rig
rate. Commands take effect ``command_delay`` after they are sent, through a first-order
drive lag. Every effect of the catalogue (``vss_ros.effects.Effects``) can be switched on.

The compiled kernel ``mech_step`` is shared by the batch closed loop (``simulate``) and the
real-time plant node (``Plant``), so a recording of either is the same physics; its output
step (``vss_ros.output_model.output_step``) is the one the discrepancy analysis fits.
"""
from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field
import math

from numba import njit
import numpy as np

from vss_ros.controller import controller_step, ControllerGains, q1_reference
from vss_ros.effects import E_BACKLASH, E_ECC, E_ECC_HARM, E_HC, E_KSTOP, E_LIMIT, E_TDIST, Effects
from vss_ros.model import (
    P_J,
    P_K,
    P_KB,
    P_L,
    P_LEVER,
    spring_torque_limited,
    wall_force,
    zero_deflection_stiffness,
)
from vss_ros.output_model import (
    N_S,
    N_TRUTH,
    output_step,
    plant_constants,
    S_PHI,
    S_Q1,
    S_Q2,
    S_R,
    S_RD,
    S_V1,
    S_V2,
    TRUTH_NAMES,
    X_Q1MAX,
    X_Q1MIN,
    X_TAU_D,
)
from vss_ros.profiles import Profile
from vss_ros.rig import Rig


@dataclass(frozen=True)
class Wall:
    """The environment: stiffness [N/m] (N/m^n for Hunt-Crossley), damping [N s/m], rest
    position [m] of its contact point along the lever's path (None: the rig file's
    ``wall_rest``; the world need not match the rig file).
    """

    stiffness: float = 1000.0
    damping: float = 2.0
    rest: float | None = None

    def array(self, rig: Rig) -> np.ndarray:
        """``[Kw, Dw, xw0]`` as the kernels take it."""
        return np.array([self.stiffness, self.damping,
                         rig.wall_rest if self.rest is None else self.rest])

    def __post_init__(self) -> None:
        if not (math.isfinite(self.stiffness) and self.stiffness >= 0.0):
            raise ValueError(f'wall stiffness must be >= 0 N/m, got {self.stiffness!r}')
        if not (math.isfinite(self.damping) and self.damping >= 0.0):
            raise ValueError(f'wall damping must be >= 0 N s/m, got {self.damping!r}')
        if self.rest is not None and not math.isfinite(self.rest):
            raise ValueError(f'wall rest position must be finite [m], got {self.rest!r}')


@njit(cache=True)
def mech_step(s, u, p, eff, wall, dt):
    """Advance the mechanics by ``dt`` [s] with effective drive setpoints ``u`` (in place).

    Stoermer-Verlet (kick-drift-kick) for the output: second order, so the sampled position
    carries no half-step time shift (a first-order scheme's shift of dt/2 shows up as fake
    wall damping of about Kvsa dt / (2 L^2) in the estimates).
    """
    # the drives: first-order velocity lag, integrated exactly over the step (the position
    # by the lagging velocity's integral, not its end value)
    tau_d = p[X_TAU_D]
    if tau_d > 0.0:
        a = 1.0 - math.exp(-dt / tau_d)
        m = tau_d * a
    else:
        a, m = 1.0, 0.0
    q2_old = s[S_Q2]
    d1 = u[0] * dt + (s[S_V1] - u[0]) * m
    d2 = u[1] * dt + (s[S_V2] - u[1]) * m
    s[S_V1] += a * (u[0] - s[S_V1])
    s[S_V2] += a * (u[1] - s[S_V2])
    q1 = s[S_Q1] + d1
    if q1 < p[X_Q1MIN]:
        q1 = p[X_Q1MIN]
    elif q1 > p[X_Q1MAX]:
        q1 = p[X_Q1MAX]
    s[S_Q1] = q1
    s[S_Q2] += d2
    output_step(s, zero_deflection_stiffness(q1, p[P_K], p[P_L]), q2_old, p, eff, wall, dt)


@njit(cache=True)
def disturb(s, p, eff, dt, xi):
    """The unmodelled white torque at the output (``torque_disturbance`` [Nm/sqrt(Hz)])
    over ``dt`` [s]: a velocity impulse of ``sqrt(dt)`` its size over J, for a standard
    normal ``xi`` (the spectral density the estimator's ``torque_noise`` assumes)."""
    s[S_RD] += eff[E_TDIST] / p[P_J] * math.sqrt(dt) * xi


@njit(cache=True)
def truth_of(s, p, eff, wall, out):
    """Ground-truth quantities (``TRUTH_NAMES``) of mechanical state ``s``."""
    q1, q2, r, rd, phi = s[S_Q1], s[S_Q2], s[S_R], s[S_RD], s[S_PHI]
    k0 = zero_deflection_stiffness(q1, p[P_K], p[P_L])
    kt = k0 * math.cos(2.0 * phi)
    if abs(phi) > eff[E_LIMIT]:
        kt += eff[E_KSTOP]
    half = 0.5 * eff[E_BACKLASH]
    engaged = abs(q2 - r - phi) > half or half == 0.0
    kb = p[P_KB]
    if not engaged:
        keff = 0.0
    elif math.isinf(kb):
        keff = kt
    else:
        keff = kt * kb / (kt + kb)
    L = p[P_LEVER]
    out[0], out[1], out[2], out[3] = r, rd, q1, q2
    out[4] = r + phi
    out[5] = phi
    out[6] = kt
    out[7] = keff
    out[8] = spring_torque_limited(k0, phi, eff[E_LIMIT], eff[E_KSTOP])
    out[9] = wall_force(r * L - wall[2], L * rd, wall[0], wall[1], eff[E_HC])
    out[10] = 1.0 if r * L - wall[2] > 0.0 else 0.0


@njit(cache=True)
def quantise(x, step):
    return step * math.floor(x / step + 0.5)


@njit(cache=True)
def measure(s, hist, head, steps_delay, frac, eff, res, out):
    """Encoder readings [r, q1, q2] of the state, the output one ``sensor_delay`` late.

    ``hist`` is a ring buffer of r at the fine steps, ``head`` its newest index; the delay
    is ``steps_delay + frac`` fine steps (linear interpolation).
    """
    n = hist.shape[0]
    if steps_delay == 0 and frac == 0.0:
        r = s[S_R]
    else:
        i0 = (head - steps_delay) % n
        i1 = (head - steps_delay - 1) % n
        r = (1.0 - frac) * hist[i0] + frac * hist[i1]
    if eff[E_ECC] > 0.0:
        r += eff[E_ECC] * math.sin(eff[E_ECC_HARM] * r)
    out[0] = quantise(r, res[0])
    out[1] = quantise(s[S_Q1], res[1])
    out[2] = quantise(s[S_Q2], res[2])


@njit(cache=True)
def _closed_loop(n, sub, ts, delay_cmd, p, eff, wall, res, gains, q1ref, q2ref, q2refd, s,
                 nhist, steps_delay, frac, seed):
    dt = ts / sub
    np.random.seed(seed)
    hist = np.full(nhist, s[S_R])
    head = 0
    Y = np.empty((n, 3))
    U = np.empty((n, 2))
    T = np.empty((n, N_TRUTH))
    integ = np.zeros(2)
    ref = np.empty(3)
    tr = np.empty(N_TRUTH)
    ueff = np.zeros(2)
    for k in range(n):
        measure(s, hist, head, steps_delay, frac, eff, res, Y[k])
        truth_of(s, p, eff, wall[k], tr)
        T[k] = tr
        ref[0], ref[1], ref[2] = q1ref[k], q2ref[k], q2refd[k]
        U[k] = controller_step(integ, ref, Y[k, 1:], gains, ts)
        for j in range(sub):
            t = k * ts + j * dt
            m = int(math.floor((t - delay_cmd) / ts + 1e-9))
            if m >= 0:
                ueff[0], ueff[1] = U[m, 0], U[m, 1]
            else:
                ueff[0], ueff[1] = 0.0, 0.0
            mech_step(s, ueff, p, eff, wall[k], dt)
            if eff[E_TDIST] > 0.0:
                disturb(s, p, eff, dt, np.random.standard_normal())
            head = (head + 1) % nhist
            hist[head] = s[S_R]
    return Y, U, T


@dataclass
class Recording:
    """A simulated (or loaded) experiment: sample times and the contract signals.

    t (n,) [s]; y (n, 3) encoder readings [r, q1, q2]; u (n, 2) setpoints [u1, u2] sent at
    t; truth (n, N_TRUTH) ground truth (``TRUTH_NAMES``) or None; meta: scenario settings.
    """

    t: np.ndarray
    y: np.ndarray
    u: np.ndarray
    truth: np.ndarray | None = None
    u_t: np.ndarray | None = None
    meta: dict = field(default_factory=dict)

    def __post_init__(self) -> None:
        if self.u_t is None:
            self.u_t = self.t.copy()

    def first_contact(self) -> float | None:
        """Time [s] the output first touched the wall (ground truth; None: never)."""
        idx = np.flatnonzero(self.truth[:, TRUTH_NAMES.index('contact')] > 0.5)
        return float(self.t[idx[0]]) if idx.size else None


def initial_state(rig: Rig, q1: float, q2: float = 0.0, r: float = 0.0) -> np.ndarray:
    s = np.zeros(N_S)
    s[S_Q1], s[S_Q2], s[S_R] = q1, q2, r
    return s


def simulate(rig: Rig, duration: float, *, kvsa_reference: float | np.ndarray = 400.0,
             wall: Wall | Sequence[tuple[float, Wall]] | None = None,
             profile: Profile | None = None,
             effects: Effects | None = None, substeps: int | None = None,
             gains: ControllerGains | None = None, seed: int | None = None) -> Recording:
    """Simulate the closed-loop rig for ``duration`` seconds.

    ``kvsa_reference`` [Nm/rad] is a number or one value per sample (stiffness steps).
    ``wall`` is one wall, or a schedule ``[(t_start [s], Wall), ...]`` (the first from 0 s):
    a wall that changes while in contact, moves away, or comes back different.
    ``substeps`` defaults to a mechanics step of at most 0.25 ms. ``seed``: of the
    ``torque_disturbance`` (default: the profile's seed).
    """
    steps = [(0.0, wall or Wall())] if not isinstance(wall, (list, tuple)) else list(wall)
    if not steps or steps[0][0] != 0.0 or any(b[0] <= a[0] for a, b in zip(steps, steps[1:])):
        raise ValueError('a wall schedule needs increasing start times, the first at 0 s')
    profile = profile or Profile()
    effects = effects or Effects()
    gains = gains or ControllerGains()
    if not (math.isfinite(duration) and duration > 0.0):
        raise ValueError(f'duration must be > 0 s, got {duration!r}')
    ts = rig.ts
    n = int(round(duration * rig.sample_rate))
    sub = substeps or max(1, int(math.ceil(ts / 2.5e-4)))
    t = np.arange(n) * ts
    kref = np.broadcast_to(np.asarray(kvsa_reference, dtype=np.float64), (n,))
    q1ref = np.array([q1_reference(rig, float(k)) for k in np.unique(kref)])
    q1ref = q1ref[np.searchsorted(np.unique(kref), kref)]
    q2ref, q2refd = profile.evaluate(t)
    p = plant_constants(rig)
    eff = effects.array()
    dt = ts / sub
    dsteps = effects.sensor_delay / dt
    steps_delay = int(math.floor(dsteps))
    frac = dsteps - steps_delay
    nhist = steps_delay + 3
    s = initial_state(rig, q1ref[0], q2ref[0], q2ref[0])
    res = np.array([rig.r_resolution, rig.q1_resolution, rig.q2_resolution])
    W = np.empty((n, 3))
    for t0, w in steps:
        W[t >= t0 - 1e-12] = w.array(rig)
    Y, U, T = _closed_loop(n, sub, ts, rig.command_delay, p, eff, W, res, gains.array(),
                           q1ref, q2ref, np.ascontiguousarray(q2refd), s, nhist,
                           steps_delay, frac, profile.seed if seed is None else seed)
    meta = {'rig': rig.name, 'duration': duration, 'substeps': sub,
            'kvsa_reference': float(kref[0]) if np.all(kref == kref[0]) else 'schedule',
            'wall': [{'t': t0, 'stiffness': w.stiffness, 'damping': w.damping,
                      'rest': float(w.array(rig)[2])} for t0, w in steps]
                    if len(steps) > 1 else {'stiffness': steps[0][1].stiffness,
                                            'damping': steps[0][1].damping,
                                            'rest': float(steps[0][1].array(rig)[2])},
            'profile': {'kind': profile.kind, 'center': profile.center,
                        'amplitude': profile.amplitude, 'frequency': profile.frequency,
                        'seed': profile.seed},
            'effects': effects.active()}
    return Recording(t=t, y=Y, u=U, truth=T, meta=meta)


class Plant:
    """Real-time stepping of the same mechanics for the plant node.

    ``advance(commands)`` runs one sample period; ``commands`` gives the effective setpoint
    for each sub-step (the node resolves the command delay from stamps).
    """

    def __init__(self, rig: Rig, *, wall: Wall | None = None, effects: Effects | None = None,
                 q1: float | None = None, substeps: int | None = None, seed: int = 0) -> None:
        self.rig = rig
        self.rng = np.random.default_rng(seed)     # the torque_disturbance's
        self.wall = wall or Wall()
        self.effects = effects or Effects()
        self.sub = substeps or max(1, int(math.ceil(rig.ts / 2.5e-4)))
        self.dt = rig.ts / self.sub
        self.p = plant_constants(rig)
        self.res = np.array([rig.r_resolution, rig.q1_resolution, rig.q2_resolution])
        self.s = initial_state(rig, q1 if q1 is not None else q1_reference(rig, 400.0))
        self.set_effects(self.effects)
        self.time = 0.0

    def set_effects(self, effects: Effects) -> None:
        self.effects = effects
        self.eff = effects.array()
        dsteps = effects.sensor_delay / self.dt
        self.steps_delay = int(math.floor(dsteps))
        self.frac = dsteps - self.steps_delay
        self.hist = np.full(self.steps_delay + 3, self.s[S_R])
        self.head = 0

    def set_wall(self, wall: Wall) -> None:
        self.wall = wall

    def advance(self, commands: np.ndarray) -> None:
        w = self.wall.array(self.rig)
        for j in range(self.sub):
            mech_step(self.s, commands[j], self.p, self.eff, w, self.dt)
            if self.eff[E_TDIST] > 0.0:
                disturb(self.s, self.p, self.eff, self.dt, self.rng.standard_normal())
            self.head = (self.head + 1) % self.hist.shape[0]
            self.hist[self.head] = self.s[S_R]
        self.time += self.rig.ts

    def measure(self) -> np.ndarray:
        out = np.empty(3)
        measure(self.s, self.hist, self.head, self.steps_delay, self.frac, self.eff,
                self.res, out)
        return out

    def truth(self) -> np.ndarray:
        out = np.empty(N_TRUTH)
        truth_of(self.s, self.p, self.eff, self.wall.array(self.rig), out)
        return out
