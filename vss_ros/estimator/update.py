"""TODO."""
from __future__ import annotations

import math

from numba import njit
import numpy as np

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

# The wall's place is learnt only once Kw is known to a third (its sd below Kw / 3): the
# place acts on the force through Kw (d force / d xw0 = -Kw), and a linearisation about a
# Kw that is still +-3000 N/m moved the place on the noise. In the first 0.3 s after a
# contact was found the filter took the wall 1.4 mm far at 12 and 14 bit (Dw 29 for 2), and
# 0.8 mm at 10 bit, where the slow information kept a third of it at 60 s (the 10-bit
# offsets' Kw +0.80 +- 0.61 %); with the place held +0.25 and +0.11 mm at 12 and 14 bit,
# +0.31 mm at 10 bit, Kw +0.11 +- 0.62 % (benchmarks/first_contact.py). With an exact
# reading the place does not move in that time either (24 bit: the fit's -0.5 mm stays).
# Not a place the detector could not fit (no kink in its window: the prior's place, 10 mm
# wide): held, Kw never got to a third (an 11-bit wall 5 mm off: 369 +- 216 N/m at 60 s),
# so that one is learnt from the first sample (``Mem.PLACE_FREE``), as before the hold.
PLACE_HOLD_Z = 3.0


@njit(cache=True)
def _q1_cell(x, P, cfg, mem):
    """Renew the pivot encoder's error ``q1_error`` [m] (its reading minus the pivot's
    position) once the pivot has moved a step from where the error was drawn.

    A parked pivot's reading is off by the same amount for as long as it stays parked (the
    drives hold it within a fraction of a step; the reading toggles between two counts at
    most), and the Kvsa reading K0(q1) cos(2 phi_s) with it: on the rig file's rig at
    Kvsa 400 the pivot sat 0.40 steps from its reading, the Kvsa reading 0.068 % low, in
    every recording. Taken as white noise that error averages away, and the filter took
    Kvsa, Kw and Dw to within 0.02 % while all three were 0.05-0.07 % off (24-bit output
    encoder, Dw 500: Dw's interval held the truth 14-17 % of the time). Held as a state, it
    is one draw, uniform over the step (variance step^2 / 12), and a new independent one
    once the pivot has moved on a step (the quantisation error of a moving encoder
    decorrelates over one step of travel). It is considered, not estimated (a Schmidt
    filter: zero gain, its covariance carried): the dynamics tell little about it, and
    estimated, the innovations of a wall change pushed it 2.4 steps off (a quantisation
    error is at most half a step) where nothing brought it back, Kw after a softer wall at
    14 bit 1 % off with its interval holding the truth 0-4 % of the time."""
    if abs(x[State.Q1] - mem[Mem.Q1_CELL]) < cfg[Cfg.Q1_STEP]:
        return
    mem[Mem.Q1_CELL] = x[State.Q1]
    for a in range(x.shape[0]):
        P[a, State.Q1_ERROR] = 0.0
        P[State.Q1_ERROR, a] = 0.0
    P[State.Q1_ERROR, State.Q1_ERROR] = cfg[Cfg.Q1_STEP] ** 2 / 12.0


@njit(cache=True)
def ekf_update(x, P, z, cfg, phys, mem, y_out, s_out):
    """Correct the prior at t(k) with ``z = [r, q1, q2, r_dot_svf]`` (NaN: missing).

    Writes the innovations and their variances to ``y_out``/``s_out`` (5 entries: r, q1, q2,
    r_dot, Kvsa; NaN where unused) and accumulates the NIS in ``mem``.
    """
    K = np.empty(x.shape[0])
    if mem[Mem.CONTACT] == 0.0:
        freeze = FREEZE_WALL
    elif x[State.KW] < PLACE_HOLD_Z * math.sqrt(P[State.KW, State.KW]):
        freeze = 0 if mem[Mem.PLACE_FREE] > 0.0 else FREEZE_PLACE
    else:
        freeze = 0
        mem[Mem.PLACE_FREE] = 0.0     # Kw known: from here the place is the data's, and held
        if mem[Mem.PASS] == 0.0:
            mem[Mem.PASS] = 1.0   # ... and a slow contact is run again about it
    for i in range(5):
        y_out[i] = np.nan
        s_out[i] = np.nan
    rstep = cfg[Cfg.R_STEP]
    ts = cfg[Cfg.TS]
    # output encoder: quantisation-aware variance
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
        if cfg[Cfg.FADE_TIME] > 0.0:
            mem[Mem.FADE_NIS] += (y * y / s_out[0] - mem[Mem.FADE_NIS]) * min(ts / cfg[Cfg.FADE_TIME], 1.0)
        # against the reading's own variance: the inflation is its error's persistence
        learn_torque_noise(mem, cfg, y, s_out[0] - R + R0)
    if not math.isnan(z[1]):
        y = z[1] - x[State.Q1]
        y_out[1] = y
        s_out[1] = scalar_update(x, P, State.Q1, y, cfg[Cfg.Q1_STEP] ** 2 / 12.0, freeze, K)
    if not math.isnan(z[2]):
        y = z[2] - x[State.Q2]
        y_out[2] = y
        s_out[2] = scalar_update(x, P, State.Q2, y, cfg[Cfg.Q2_STEP] ** 2 / 12.0, freeze, K)
    if not math.isnan(z[3]) and not math.isinf(cfg[Cfg.R_DOT_NOISE]):
        y = z[3] - x[State.R_DOT]
        y_out[3] = y
        s_out[3] = scalar_update(x, P, State.R_DOT, y, cfg[Cfg.R_DOT_NOISE] ** 2, freeze, K)
    if cfg[Cfg.USE_KVSA] > 0.0 and not (math.isnan(z[0]) or math.isnan(z[1])
                                      or math.isnan(z[2])):
        k, lp = phys[P_K], phys[P_L]
        phi = z[2] - z[0]
        k0 = zero_deflection_stiffness(z[1], k, lp)
        # Kvsa at the spring's own deflection (SPEC 1.1: phi = q2s - r), the belt's stretch
        # taken off: at the total q2 - r it read 2 phi^2 (1 - share^2) low
        phis = spring_deflection(phi, k0, phys[P_KB], cfg[Cfg.BELT] > 0.0)
        c2, s2 = math.cos(2.0 * phis), math.sin(2.0 * phis)
        km = k0 * c2
        # encoder noise propagated through Kvsa(q1, q2, r) at that deflection: with the belt
        # in series (Kb (phi - phis) = K0/2 sin(2 phis)) phis moves Kb / (Kb + Kvsa) as fast
        # as phi, and with K0 by -sin(2 phis) / (2 (Kb + Kvsa))
        if cfg[Cfg.BELT] > 0.0:
            den = phys[P_KB] + km
            dphis, dphis_dk0 = phys[P_KB] / den, -0.5 * s2 / den
        else:
            dphis, dphis_dk0 = 1.0, 0.0
        dq1 = dk0_dq1(z[1], k, lp) * (c2 - 2.0 * k0 * s2 * dphis_dk0)
        dphi = 2.0 * k0 * s2 * dphis
        # the pivot's error: persistent (``q1_error``, ``_q1_cell``), and a white share
        # for the reading's toggling between two counts
        R = (dq1 ** 2 * cfg[Cfg.Q1_STEP] ** 2 + dphi ** 2 * (cfg[Cfg.Q2_STEP] ** 2 + rstep ** 2)) / 12.0
        R += (cfg[Cfg.KVSA_FLOOR] * (1.0 + abs(km))) ** 2
        _q1_cell(x, P, cfg, mem)
        y = km - x[State.KVSA]          # (q1_error's mean is zero: considered, never moved)
        y_out[4] = y
        s_out[4] = pair_update(x, P, State.KVSA, State.Q1_ERROR, dq1, y, R, freeze, K)
    # estimate projection onto Kw >= 0 (a wall does not push with its stiffness): a negative
    # Kw has no effect in the dynamics (clamped there), so left in the state it drifts where
    # the Jacobian says it matters and the prediction says it does not. Along the
    # covariance (``project_state``): the bound alone left Dw where a negative Kw had been
    # compensating it, and a fresh 14-bit start on 200 N/m locked at Kw 0, Dw 600 +- 1.5 on
    # two of four motions
    if x[State.KW] < 0.0:
        project_state(x, P, State.KW, 0.0)
    # ... and of Dw onto Dw >= 0 (a passive wall): the samples of a change itself (the force
    # drops or jumps at once) look like a wall that gives energy (a fresh Dw took that as
    # -50 N s/m with a tight interval at 14 bit), and a wall found with its position unknown
    # started at Dw -36 N s/m (14 bit). Clamped instead, a fresh 14-bit start took 34 s
    if x[State.DW] < 0.0:
        project_state(x, P, State.DW, 0.0)
    # ... and of the wall position onto its prior's 3-sigma range: with a damping-dominated
    # wall (Dw 500) Kw, Dw and xw0 trade against each other at first, and xw0 ran 10 sigma
    # away (to -100 mm) while Kw fell to 30 N/m
    lo = cfg[Cfg.WALL_REST] - 3.0 * cfg[Cfg.WALL_REST_STD]
    hi = cfg[Cfg.WALL_REST] + 3.0 * cfg[Cfg.WALL_REST_STD]
    if x[State.WALL_REST] < lo:
        x[State.WALL_REST] = lo
    elif x[State.WALL_REST] > hi:
        x[State.WALL_REST] = hi
    nis = 0.0
    for i in range(3):
        if not math.isnan(y_out[i]):
            nis += y_out[i] * y_out[i] / s_out[i]
            mem[Mem.NIS_N] += 1.0
    mem[Mem.NIS_SUM] += nis
