"""The rig's output dynamics over one sample, with their Jacobian (docs/model.md).

Stoermer-Verlet sub-steps with the damping split trapezoidally: a half kick with the forces
and the damping at the start (explicit), the drift, a half kick with the forces at the end
and the damping at the end velocity (implicit); second order, so the damping force stays at
the position's time (a first-order step reads a brisk motion against a stiff damper as
stiffness). The motors follow their setpoints with the drives' first-order lag, integrated
exactly over each sub-step (``dynamics.drive``). Dry friction is an implicit stick-slip.
"""
from __future__ import annotations

import math

from numba import njit

from vss_ros.estimator.dynamics import spring_accel, wall_accel
from vss_ros.estimator.layout import Cfg, N_STATES, State
from vss_ros.model import (
    d2k0_dq1,
    dk0_dq1,
    P_DVSA,
    P_J,
    P_K,
    P_KB,
    P_L,
    P_LEVER,
    zero_deflection_stiffness,
)


@njit(cache=True)
def _clipped_wall(r, rd, kw, dw, xw0, found, unilateral, cfg, L, J):
    """The wall's share of the acceleration at (r, rd) (``wall_accel``): in contact when
    found and penetrated, and not where the string would push (the force clipped at 0)."""
    c = 1.0 if found and r * L - xw0 > 0.0 else 0.0
    w = wall_accel(r, kw, dw, xw0, c, cfg, L, J)
    if c > 0.0 and unilateral and w[2] + w[3] * rd < 0.0:
        w = wall_accel(r, kw, dw, xw0, 0.0, cfg, L, J)
    return w


@njit(cache=True)
def _kvsa_rate(q1, rd, u1, u2, phi_s, k, lp, kb, belt):
    """Kvsa's rate [Nm/rad/s] through q1, q2 and r (docs/model.md) and its partials in the
    spring's own deflection phi_s, in r_dot and in q1. Kvsa = K0(q1) cos(2 phi_s): phi_s
    moves at the share of the deflection's rate the belt leaves it (and with q1 through
    K0)."""
    k0 = zero_deflection_stiffness(q1, k, lp)
    k0p = dk0_dq1(q1, k, lp)
    k0pp = d2k0_dq1(q1, k, lp)
    cs, sn = math.cos(2.0 * phi_s), math.sin(2.0 * phi_s)
    w = u2 - rd
    if belt:
        dd = kb + k0 * cs
        ws = (kb * w - 0.5 * k0p * sn * u1) / dd
        dws_dps = (-k0p * cs * u1 + 2.0 * k0 * sn * ws) / dd
        dws_dq1 = (-0.5 * k0pp * sn * u1 - ws * k0p * cs) / dd
        dws_dw = kb / dd
    else:
        ws, dws_dps, dws_dq1, dws_dw = w, 0.0, 0.0, 1.0
    kdot = k0p * cs * u1 - 2.0 * k0 * sn * ws
    dkd_dps = -2.0 * k0p * sn * u1 - 4.0 * k0 * cs * ws - 2.0 * k0 * sn * dws_dps
    dkd_drd = 2.0 * k0 * sn * dws_dw
    dkd_dq1 = k0pp * cs * u1 - 2.0 * k0p * sn * ws - 2.0 * k0 * sn * dws_dq1
    return kdot, dkd_dps, dkd_drd, dkd_dq1


@njit(cache=True)
def _jacobian_rows(F, gh, h, den, stuck, dk, e, rowr, rowrd, rowk):
    """F <- Fh F for one sub-step: only the rows of r, r_dot and Kvsa differ from the
    identity. ``gh``: d rd_half / d x; ``dk`` = (dKdot/d r_dot, /d q1, /d q2, /d Kvsa);
    ``e`` = the end's half-kick slopes in (r, q2, Kvsa, Kw, Dw, xw0) after friction."""
    n = N_STATES
    for j in range(n):
        f_h = 0.0
        for m in range(n):
            f_h += gh[m] * F[m, j]
        f_r = F[State.R, j] + h * f_h
        f_k = F[State.KVSA, j] + h * (dk[0] * F[State.R_DOT, j] + dk[1] * F[State.Q1, j]
                                      + dk[2] * (F[State.Q2, j] - F[State.R, j])
                                      + dk[3] * F[State.KVSA, j])
        if stuck:
            f_rd = 0.0
        else:
            f_rd = (f_h + e[0] * f_r + e[1] * F[State.Q2, j] + e[2] * f_k
                    + e[3] * F[State.KW, j] + e[4] * F[State.DW, j]
                    + e[5] * F[State.WALL_REST, j]) / den
        rowr[j] = f_r
        rowrd[j] = f_rd
        rowk[j] = f_k
    for j in range(n):
        F[State.R, j] = rowr[j]
        F[State.R_DOT, j] = rowrd[j]
        F[State.KVSA, j] = rowk[j]


@njit(cache=True)
def integrate(x, u, cfg, phys, found, unilateral, nsub, F, gh, dk, e, rows):
    """Integrate r, r_dot, q1, q2 and Kvsa over one sample in ``nsub`` sub-steps, in place,
    and F <- the sample's Jacobian (F starts as the identity). ``u = [u1, u2, e1, e2]`` the
    setpoints [m/s, rad/s] and the drives' velocity errors at the sample's start; ``gh``,
    ``dk``, ``e`` and ``rows`` (3, n) are work arrays."""
    ts = cfg[Cfg.TS]
    k, lp, J, dvsa, kb = phys[P_K], phys[P_L], phys[P_J], phys[P_DVSA], phys[P_KB]
    L = phys[P_LEVER]
    belt = cfg[Cfg.BELT] > 0.0
    h = ts / nsub
    half = 0.5 * h
    # the drives' velocity errors decay by ``decay`` per sub-step; ``share``: a sub-step's
    # mean of the error as a share of its value at the sub-step's start
    tau = cfg[Cfg.DRIVE_TAU]
    decay = math.exp(-h / tau) if tau > 0.0 else 0.0
    share = tau / h * (1.0 - decay)
    s1 = spring_accel(x[State.R], x[State.Q2], x[State.KVSA], u[1] + u[3] * share, cfg, J,
                      dvsa, kb, belt)
    for _sub in range(nsub):
        r, rd, q1, q2 = x[State.R], x[State.R_DOT], x[State.Q1], x[State.Q2]
        kv, kw, dw, xw0 = x[State.KVSA], x[State.KW], x[State.DW], x[State.WALL_REST]
        u1, u2 = u[0] + u[2] * share, u[1] + u[3] * share
        share *= decay
        # the spring's share at a sub-step's end is the next one's start
        as0, bs0, das0_r, das0_q2, das0_k, dbs0_k, phi_s, dps_dpe, dps_dkv, dpe = s1
        (aw0, bw0, _fe0, _fd0, daw0_r, daw0_kw, daw0_xw, dbw0_r, dbw0_dw,
         dbw0_xw) = _clipped_wall(r, rd, kw, dw, xw0, found, unilateral, cfg, L, J)
        bd0 = bs0 + bw0
        rd_half = rd + half * (as0 + aw0 - bd0 * rd)
        r_new = r + h * rd_half
        q2_new = q2 + h * u2
        kdot, dkd_dps, dkd_drd, dkd_dq1 = _kvsa_rate(q1, rd, u1, u2, phi_s, k, lp, kb, belt)
        dk[0] = dkd_drd
        dk[1] = dkd_dq1
        dk[2] = dkd_dps * dps_dpe * dpe
        dk[3] = dkd_dps * dps_dkv
        kv_new = kv + h * kdot
        # the second half kick, at the drifted state, the clip decided with the velocity
        # the implicit half ends at (a complementarity)
        s1 = spring_accel(r_new, q2_new, kv_new, u2, cfg, J, dvsa, kb, belt)
        as1, bs1, das1_r, das1_q2, das1_k, dbs1_k = s1[0], s1[1], s1[2], s1[3], s1[4], s1[5]
        c1 = 1.0 if found and r_new * L - xw0 > 0.0 else 0.0
        aw1, bw1, fe1, fd1, daw1_r, daw1_kw, daw1_xw, dbw1_r, dbw1_dw, dbw1_xw = \
            wall_accel(r_new, kw, dw, xw0, c1, cfg, L, J)
        den = 1.0 + half * (bs1 + bw1)
        rd_new = (rd_half + half * (as1 + aw1)) / den
        if c1 > 0.0 and unilateral and fe1 + fd1 * rd_new < 0.0:
            aw1, bw1, fe1, fd1, daw1_r, daw1_kw, daw1_xw, dbw1_r, dbw1_dw, dbw1_xw = \
                wall_accel(r_new, kw, dw, xw0, 0.0, cfg, L, J)
            den = 1.0 + half * (bs1 + bw1)
            rd_new = (rd_half + half * (as1 + aw1)) / den
        stuck = False
        fimp = h * cfg[Cfg.FRICTION] / (J * den)
        if fimp > 0.0:
            if abs(rd_new) <= fimp:
                rd_new, stuck = 0.0, True
            else:
                rd_new = rd_new - fimp if rd_new > 0.0 else rd_new + fimp
        for j in range(N_STATES):
            gh[j] = 0.0
        gh[State.R] = half * (das0_r + daw0_r - dbw0_r * rd)
        gh[State.R_DOT] = 1.0 - half * bd0
        gh[State.Q2] = half * das0_q2
        gh[State.KVSA] = half * (das0_k - dbs0_k * rd)
        gh[State.KW] = half * daw0_kw
        gh[State.DW] = -half * dbw0_dw * rd
        gh[State.WALL_REST] = half * (daw0_xw - dbw0_xw * rd)
        e[0] = half * (das1_r + daw1_r - dbw1_r * rd_new)
        e[1] = half * das1_q2
        e[2] = half * (das1_k - dbs1_k * rd_new)
        e[3] = half * daw1_kw
        e[4] = -half * dbw1_dw * rd_new
        e[5] = half * (daw1_xw - dbw1_xw * rd_new)
        _jacobian_rows(F, gh, h, den, stuck, dk, e, rows[0], rows[1], rows[2])
        x[State.R] = r_new
        x[State.R_DOT] = rd_new
        x[State.Q1] = q1 + h * u1
        x[State.Q2] = q2_new
        x[State.KVSA] = kv_new
