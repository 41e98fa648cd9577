"""The filter's measurement update at t(k) (docs/model.md, the estimator's update).

Scalar Joseph-form updates (``kalman``) for the output, pivot and motor-2 encoders, the
SVF's r_dot when it is used, and the Kvsa reading ``K0(q1) cos(2 phi_s)`` of the encoders;
the output reading's variance is inflated by the samples its quantisation error persists
(quantisation is not white noise when the lever moves less than a step per sample). The
wall states take no gain out of contact, the wall place none until Kw is known
(PLACE_HOLD_Z); afterwards Kw, Dw are projected onto a passive wall and the place onto its
prior's 3-sigma range.
"""
from __future__ import annotations

import math

from numba import njit
import numpy as np

from vss_ros.estimator.glr import glr_reading
from vss_ros.estimator.kalman import (
    FREEZE_PLACE,
    FREEZE_WALL,
    pair_update,
    project_state,
    scalar_update,
)
from vss_ros.estimator.layout import Cfg, Mem, State
from vss_ros.estimator.noise import learn_torque_noise
from vss_ros.model import dk0_dq1, P_K, P_KB, P_L, spring_deflection, zero_deflection_stiffness

# The wall's place is learnt once Kw is known to a third (its sd below Kw / PLACE_HOLD_Z):
# the place acts on the force through Kw (d force / d xw0 = -Kw), and a linearisation about
# a Kw still +-3000 N/m wide moves the place on the noise. A place the contact detector
# could not fit (no kink in its window, ``Mem.PLACE_FREE``) is learnt from the first sample.
PLACE_HOLD_Z = 3.0


@njit(cache=True)
def _q1_cell(x, P, cfg, mem):
    """Renew the pivot encoder's error ``q1_error`` [m] (its reading minus the pivot's
    position) once the pivot has moved a step from where the error was drawn.

    A parked pivot's reading is off by one error for as long as it stays parked, and the
    Kvsa reading with it: taken as white noise it averages away and Kvsa, Kw, Dw come out
    overconfident. Held as a state it is one draw, uniform over the step (variance
    step^2 / 12), renewed once the pivot has moved on a step; considered, not estimated
    (a Schmidt filter: zero gain, its covariance carried)."""
    if abs(x[State.Q1] - mem[Mem.Q1_CELL]) < cfg[Cfg.Q1_STEP]:
        return
    mem[Mem.Q1_CELL] = x[State.Q1]
    for a in range(x.shape[0]):
        P[a, State.Q1_ERROR] = 0.0
        P[State.Q1_ERROR, a] = 0.0
    P[State.Q1_ERROR, State.Q1_ERROR] = cfg[Cfg.Q1_STEP] ** 2 / 12.0


@njit(cache=True)
def _freeze(x, P, mem):
    """The gain mask of this update (``kalman.pair_update``): the wall out of contact, its
    place while Kw is not yet known to a third. Kw known: the place is the data's from
    here, and a slow contact's second pass becomes due (``rerun.relinearise``)."""
    if mem[Mem.CONTACT] == 0.0:
        return FREEZE_WALL
    if x[State.KW] < PLACE_HOLD_Z * math.sqrt(P[State.KW, State.KW]):
        return 0 if mem[Mem.PLACE_FREE] > 0.0 else FREEZE_PLACE
    mem[Mem.PLACE_FREE] = 0.0
    if mem[Mem.PASS] == 0.0:
        mem[Mem.PASS] = 1.0
    return 0


@njit(cache=True)
def _kvsa_reading(x, P, z, cfg, phys, mem, freeze, K):
    """Update with the Kvsa reading of the encoders [Nm/rad]: K0(q1) cos(2 phi_s) at the
    spring's own deflection phi_s (the belt's stretch taken off, docs/model.md), its
    variance the encoders' quantisation propagated through it, the pivot's share as the
    considered ``q1_error`` (its mean zero, never moved). Returns (innovation, variance)."""
    k, lp = phys[P_K], phys[P_L]
    k0 = zero_deflection_stiffness(z[1], k, lp)
    phis = spring_deflection(z[2] - z[0], k0, phys[P_KB], cfg[Cfg.BELT] > 0.0)
    c2, s2 = math.cos(2.0 * phis), math.sin(2.0 * phis)
    km = k0 * c2
    # with the belt in series phis moves Kb / (Kb + Kvsa) as fast as phi, and with K0 by
    # -sin(2 phis) / (2 (Kb + Kvsa))
    if cfg[Cfg.BELT] > 0.0:
        den = phys[P_KB] + km
        dphis, dphis_dk0 = phys[P_KB] / den, -0.5 * s2 / den
    else:
        dphis, dphis_dk0 = 1.0, 0.0
    dq1 = dk0_dq1(z[1], k, lp) * (c2 - 2.0 * k0 * s2 * dphis_dk0)
    dphi = 2.0 * k0 * s2 * dphis
    R = (dq1 ** 2 * cfg[Cfg.Q1_STEP] ** 2
         + dphi ** 2 * (cfg[Cfg.Q2_STEP] ** 2 + cfg[Cfg.R_STEP] ** 2)) / 12.0
    R += (cfg[Cfg.KVSA_FLOOR] * (1.0 + abs(km))) ** 2
    _q1_cell(x, P, cfg, mem)
    y = km - x[State.KVSA]
    S = pair_update(x, P, State.KVSA, State.Q1_ERROR, dq1, y, R, freeze, K)
    glr_reading(mem, State.KVSA, State.Q1_ERROR, dq1, K, y, S)
    return y, S


@njit(cache=True)
def _project_wall(x, P, cfg):
    """Kw and Dw onto a passive wall (>= 0) along the covariance (``kalman.project_state``:
    a negative Kw or Dw has no effect in the dynamics, so left in the state it drifts), the
    place onto its prior's 3-sigma range."""
    if x[State.KW] < 0.0:
        project_state(x, P, State.KW, 0.0)
    if x[State.DW] < 0.0:
        project_state(x, P, State.DW, 0.0)
    lo = cfg[Cfg.WALL_REST] - 3.0 * cfg[Cfg.WALL_REST_STD]
    hi = cfg[Cfg.WALL_REST] + 3.0 * cfg[Cfg.WALL_REST_STD]
    if x[State.WALL_REST] < lo:
        x[State.WALL_REST] = lo
    elif x[State.WALL_REST] > hi:
        x[State.WALL_REST] = hi


@njit(cache=True)
def ekf_update(x, P, z, cfg, phys, mem, y_out, s_out):
    """Correct the prior at t(k) with ``z = [r, q1, q2, r_dot_svf]`` (NaN: missing).

    Writes the innovations and their variances to ``y_out``/``s_out`` (5 entries: r, q1, q2,
    r_dot, Kvsa; NaN where unused) and accumulates the NIS in ``mem``.
    """
    K = np.empty(x.shape[0])
    freeze = _freeze(x, P, mem)
    for i in range(5):
        y_out[i] = np.nan
        s_out[i] = np.nan
    rstep = cfg[Cfg.R_STEP]
    ts = cfg[Cfg.TS]
    if not math.isnan(z[0]):
        R0 = rstep * rstep / 12.0
        R = R0
        if cfg[Cfg.QUANT_AWARE] > 0.0:
            speed = abs(x[State.R_DOT]) * ts
            n_corr = rstep / speed if speed > 0.0 else cfg[Cfg.QUANT_MAX]
            R *= min(max(n_corr, 1.0), cfg[Cfg.QUANT_MAX])
        y = z[0] - x[State.R]
        y_out[0] = y
        s_out[0] = scalar_update(x, P, State.R, y, R, freeze, K)
        glr_reading(mem, State.R, State.R, 0.0, K, y, s_out[0])
        # against the reading's own variance: the inflation is its error's persistence
        learn_torque_noise(mem, cfg, y, s_out[0] - R + R0)
    if not math.isnan(z[1]):
        y = z[1] - x[State.Q1]
        y_out[1] = y
        s_out[1] = scalar_update(x, P, State.Q1, y, cfg[Cfg.Q1_STEP] ** 2 / 12.0, freeze, K)
        glr_reading(mem, State.Q1, State.Q1, 0.0, K, y, s_out[1])
    if not math.isnan(z[2]):
        y = z[2] - x[State.Q2]
        y_out[2] = y
        s_out[2] = scalar_update(x, P, State.Q2, y, cfg[Cfg.Q2_STEP] ** 2 / 12.0, freeze, K)
        glr_reading(mem, State.Q2, State.Q2, 0.0, K, y, s_out[2])
    if not math.isnan(z[3]) and not math.isinf(cfg[Cfg.R_DOT_NOISE]):
        y = z[3] - x[State.R_DOT]
        y_out[3] = y
        s_out[3] = scalar_update(x, P, State.R_DOT, y, cfg[Cfg.R_DOT_NOISE] ** 2, freeze, K)
        glr_reading(mem, State.R_DOT, State.R_DOT, 0.0, K, y, s_out[3])
    if cfg[Cfg.USE_KVSA] > 0.0 and not (math.isnan(z[0]) or math.isnan(z[1])
                                        or math.isnan(z[2])):
        y, s = _kvsa_reading(x, P, z, cfg, phys, mem, freeze, K)
        y_out[4] = y
        s_out[4] = s
    _project_wall(x, P, cfg)
    nis = 0.0
    for i in range(3):
        if not math.isnan(y_out[i]):
            nis += y_out[i] * y_out[i] / s_out[i]
            mem[Mem.NIS_N] += 1.0
    mem[Mem.NIS_SUM] += nis
