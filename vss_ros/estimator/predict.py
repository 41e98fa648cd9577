"""TODO."""
from __future__ import annotations

import math

from numba import njit
import numpy as np

from vss_ros.estimator.absence import _watch_absence
from vss_ros.estimator.change import _watch_change
from vss_ros.estimator.contact import _watch_contact
from vss_ros.estimator.dynamics import (
    _bilinear_force_var,
    _project,
    _spring_accel,
    _wall_accel,
    MAX_SUBSTEPS,
    SUBSTEP_DAMPING,
    wall_contact,
)
from vss_ros.estimator.fading import _fade
from vss_ros.estimator.layout import Cfg, Mem, N_STATES, State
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

XW_WALK_TIME = 1.0      # [s] in contact over which the wall place's random walk decays


@njit(cache=True)
def ekf_predict(x, P, u, ul, cfg, phys, qc, mem, buf):
    """Predict from t(k) to t(k+1) in place.

    ``u = [u1, u2, e1, e2]``: the drives' setpoints in effect over the interval [m/s,
    rad/s] and their velocity errors at its start (``_drive``), ``ul = [T_w_dot, r_dot,
    r_ddot, q2_dot, q2_ddot]`` the update-law inputs from the SVF (NaN: update law off this
    step; ``update_law.wall_torque_rate``), ``qc``
    the continuous process-noise densities (``process_noise``), ``mem`` the bookkeeping
    (``new_memory``) and ``buf`` the contact detector's history (``new_history``).
    """
    _watch_contact(x, P, ul, cfg, phys, mem, buf)
    _watch_change(x, P, ul, cfg, phys, mem)
    _watch_absence(x, P, ul, cfg, phys, mem)
    n = N_STATES
    ts = cfg[Cfg.TS]
    k, lp, J, dvsa, kb = phys[P_K], phys[P_L], phys[P_J], phys[P_DVSA], phys[P_KB]
    L = phys[P_LEVER]
    belt = cfg[Cfg.BELT] > 0.0
    found = mem[Mem.FOUND] > 0.0
    unilateral = cfg[Cfg.UNILATERAL] > 0.0
    if not found:
        contact = 0.0
    elif unilateral:
        contact = wall_contact(x, L)
    else:
        contact = 1.0 if x[State.R] * L - x[State.WALL_REST] > 0.0 else 0.0
    mem[Mem.CONTACT] = contact
    # sub-steps: the configured number, or more while a stiff damper is in contact, so that
    # h (Dvsa + Dw L^2) / J <= SUBSTEP_DAMPING: at Dw 500 N s/m (14 bit, 400 Hz) 8 sub-steps
    # gave 0.58, the implicit step's decay 13 % off, and Kw, Dw came out 0.2-0.4 % off with
    # intervals of 0.1 % (coverage down to 19 %)
    nsub = int(cfg[Cfg.SUBSTEPS])
    if contact > 0.0:
        rate = (dvsa + max(x[State.DW], 0.0) * L * L) / J
        nsub = max(nsub, min(int(math.ceil(ts * rate / SUBSTEP_DAMPING)), MAX_SUBSTEPS))
    h = ts / nsub
    F = np.eye(n)
    tmp = np.empty((n, n))
    rowr, rowrd, rowk = np.empty(n), np.empty(n), np.empty(n)
    half = 0.5 * h
    gh = np.zeros(n)   # d rd_half / d x of a sub-step
    # the drives' velocity errors decay by ``decay`` per sub-step; ``share``: a sub-step's
    # mean of the error as a share of its value at the sub-step's start (``_drive``)
    tau = cfg[Cfg.DRIVE_TAU]
    decay = math.exp(-h / tau) if tau > 0.0 else 0.0
    share = tau / h * (1.0 - decay)
    # the spring's share at a sub-step's end is the next one's start (computed once)
    as1, bs1, das1_r, das1_q2, das1_k, dbs1_k = 0.0, 0.0, 0.0, 0.0, 0.0, 0.0
    phi_s1, dps_dpe1, dps_dkv1, dpe1 = 0.0, 0.0, 0.0, 0.0
    for sub in range(nsub):
        r, rd, q1, q2, kv, kw, dw, xw0 = x[0], x[1], x[2], x[3], x[4], x[5], x[6], x[7]
        u1, u2 = u[0] + u[2] * share, u[1] + u[3] * share
        share *= decay
        # Stoermer-Verlet with the damping split trapezoidally: a half kick with the forces
        # and the damping at the start (explicit), the drift, a half kick with the forces at
        # the end and the damping at the end velocity (implicit). Second order: symplectic
        # Euler with implicit damping (stop 18) put the damping force a sub-step off the
        # position's, which a brisk motion against a stiff damper reads as stiffness (a
        # 1 kHz recording at Dw 108 N s/m, 1.8 Hz, the plant 16 times finer: Kw +0.5 %, the
        # unknown position +0.085 mm at 8 sub-steps, 3-4 sd off; 64 sub-steps: within
        # 0.02 %; now within 0.1 % at 4).
        if sub == 0:
            as0, bs0, das0_r, das0_q2, das0_k, dbs0_k, phi_s, dps_dpe, dps_dkv, dpe = \
                _spring_accel(r, q2, kv, u2, cfg, J, dvsa, kb, belt)
        else:
            as0, bs0, das0_r, das0_q2, das0_k, dbs0_k = as1, bs1, das1_r, das1_q2, das1_k, dbs1_k
            phi_s, dps_dpe, dps_dkv, dpe = phi_s1, dps_dpe1, dps_dkv1, dpe1
        c0 = 1.0 if found and r * L - xw0 > 0.0 else 0.0
        aw0, bw0, fe0, fd0, daw0_r, daw0_kw, daw0_xw, dbw0_r, dbw0_dw, dbw0_xw = \
            _wall_accel(r, kw, dw, xw0, c0, cfg, L, J)
        if c0 > 0.0 and unilateral and fe0 + fd0 * rd < 0.0:
            # the string cannot push: with the force clipped at zero the output moves free
            c0 = 0.0
            aw0, bw0, fe0, fd0, daw0_r, daw0_kw, daw0_xw, dbw0_r, dbw0_dw, dbw0_xw = \
                _wall_accel(r, kw, dw, xw0, c0, cfg, L, J)
        bd0 = bs0 + bw0
        rd_half = rd + half * (as0 + aw0 - bd0 * rd)
        r_new = r + h * rd_half
        q2_new = q2 + h * u2
        # Kvsa rate through q1, q2, r (SPEC 2.2) and its partials, at the start
        k0 = zero_deflection_stiffness(q1, k, lp)
        k0p = dk0_dq1(q1, k, lp)
        k0pp = d2k0_dq1(q1, k, lp)
        cs, sn = math.cos(2.0 * phi_s), math.sin(2.0 * phi_s)
        w = u2 - rd
        # Kvsa = K0(q1) cos(2 phi_s): phi_s moves at ws, the share of the deflection's rate
        # the belt leaves it (and with q1 through K0); partials exact (test_ekf's
        # finite differences)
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
        dkd_dq2 = dkd_dps * dps_dpe * dpe
        dkd_dk = dkd_dps * dps_dkv
        kv_new = kv + h * kdot
        # the second half kick, at the drifted state
        (as1, bs1, das1_r, das1_q2, das1_k, dbs1_k, phi_s1, dps_dpe1, dps_dkv1,
         dpe1) = _spring_accel(r_new, q2_new, kv_new, u2, cfg, J, dvsa, kb, belt)
        c1 = 1.0 if found and r_new * L - xw0 > 0.0 else 0.0
        aw1, bw1, fe1, fd1, daw1_r, daw1_kw, daw1_xw, dbw1_r, dbw1_dw, dbw1_xw = \
            _wall_accel(r_new, kw, dw, xw0, c1, cfg, L, J)
        den = 1.0 + half * (bs1 + bw1)
        rd_new = (rd_half + half * (as1 + aw1)) / den
        if c1 > 0.0 and unilateral and fe1 + fd1 * rd_new < 0.0:
            # clipped as above, decided with the velocity the implicit half ends at (a
            # complementarity)
            c1 = 0.0
            aw1, bw1, fe1, fd1, daw1_r, daw1_kw, daw1_xw, dbw1_r, dbw1_dw, dbw1_xw = \
                _wall_accel(r_new, kw, dw, xw0, c1, cfg, L, J)
            den = 1.0 + half * (bs1 + bw1)
            rd_new = (rd_half + half * (as1 + aw1)) / den
        stuck = False
        fimp = h * cfg[Cfg.FRICTION] / (J * den)
        if fimp > 0.0:
            # implicit stick-slip, as in the plant
            if abs(rd_new) <= fimp:
                rd_new, stuck = 0.0, True
            else:
                rd_new = rd_new - fimp if rd_new > 0.0 else rd_new + fimp
        # Jacobian of this sub-step: only the rows of r, r_dot and Kvsa differ from the
        # identity, so F <- Fh F updates just those three rows (the hot path of the step).
        # gh: d rd_half / d x; the end's partials go through r_new, q2_new, Kvsa_new
        for j in range(n):
            gh[j] = 0.0
        gh[State.R] = half * (das0_r + daw0_r - dbw0_r * rd)
        gh[State.R_DOT] = 1.0 - half * bd0
        gh[State.Q2] = half * das0_q2
        gh[State.KVSA] = half * (das0_k - dbs0_k * rd)
        gh[State.KW] = half * daw0_kw
        gh[State.DW] = -half * dbw0_dw * rd
        gh[State.WALL_REST] = half * (daw0_xw - dbw0_xw * rd)
        # the end's slopes; with the velocity after friction (the friction impulse's own
        # slope through den makes that exact)
        e_r = half * (das1_r + daw1_r - dbw1_r * rd_new)
        e_q2 = half * das1_q2
        e_k = half * (das1_k - dbs1_k * rd_new)
        e_kw = half * daw1_kw
        e_dw = -half * dbw1_dw * rd_new
        e_xw = half * (daw1_xw - dbw1_xw * rd_new)
        for j in range(n):
            f_h = 0.0
            for m in range(n):
                f_h += gh[m] * F[m, j]
            f_r = F[State.R, j] + h * f_h
            f_k = F[State.KVSA, j] + h * (dkd_drd * F[State.R_DOT, j] + dkd_dq1 * F[State.Q1, j]
                                  + dkd_dq2 * (F[State.Q2, j] - F[State.R, j]) + dkd_dk * F[State.KVSA, j])
            if stuck:
                f_rd = 0.0
            else:
                f_rd = (f_h + e_r * f_r + e_q2 * F[State.Q2, j] + e_k * f_k + e_kw * F[State.KW, j]
                        + e_dw * F[State.DW, j] + e_xw * F[State.WALL_REST, j]) / den
            rowr[j] = f_r
            rowrd[j] = f_rd
            rowk[j] = f_k
        for j in range(n):
            F[State.R, j] = rowr[j]
            F[State.R_DOT, j] = rowrd[j]
            F[State.KVSA, j] = rowk[j]
        x[State.R] = r_new
        x[State.R_DOT] = rd_new
        x[State.Q1] = q1 + h * u1
        x[State.Q2] = q2_new
        x[State.KVSA] = kv_new
    # wall parameters: update law (frozen out of contact)
    tau = cfg[Cfg.SCHEDULE_TAU]
    boost_decay = math.exp(-mem[Mem.T_CONTACT] / tau)
    if contact > 0.0:
        mem[Mem.T_CONTACT] += ts
        if not math.isnan(ul[0]):
            ab = 1.0 + (cfg[Cfg.ALPHA_BOOST] - 1.0) * boost_decay
            ak, ad = cfg[Cfg.ALPHA_K] * ab, cfg[Cfg.ALPHA_D] * ab
            tdot, rd_s, rdd_s = ul[0], ul[1], ul[2]
            # regressors: r_dot, r_ddot (SPEC 2.3), or their instruments q2_dot, q2_ddot.
            # T_w_dot contains -Kvsa_eff r_dot, so with a noisy SVF r_dot the product e r_dot
            # has a bias -Kvsa_eff var(r_dot) that drags Kw far down (errors in variables);
            # the motor-side q2 derivatives move with r_dot but carry none of its noise.
            if cfg[Cfg.INSTRUMENT] > 0.0:
                pk, pd = ul[3], ul[4]
            else:
                pk, pd = rd_s, rdd_s
            kw, dw = x[State.KW], x[State.DW]
            L2 = L * L
            e = tdot - L2 * (kw * rd_s + dw * rdd_s)
            # normalised gradient step: the discrete update law stays stable for any alpha
            # (the Euler step of the continuous law diverges once Ts alpha L^2 r_ddot^2 > 2,
            # which SVF noise at 10 bit reaches); the continuous-time Lyapunov argument of
            # SPEC 2.3 holds with the positive, time-varying gain alpha / norm.
            norm = 1.0 + ts * L2 * (ak * abs(pk * rd_s) + ad * abs(pd * rdd_s))
            gk, gd = ts * ak / norm, ts * ad / norm
            # projection onto the passive wall (Kw, Dw >= 0): the law never pushes an
            # estimate below zero (standard parameter projection of adaptive control)
            x[State.KW] = _project(kw, kw + gk * e * pk)
            x[State.DW] = _project(dw, dw + gd * e * pd)
            # The law enters as a known input: its dependence on Kw, Dw through e is left
            # out of F on purpose. Kept in, the contraction 1 - g L^2 r_dot^2 shrinks P as if
            # the law brought information, and the intervals become overconfident.
    # the wall force's second-order error, from the prior (before P is propagated)
    vf = _bilinear_force_var(P, L) if contact > 0.0 and cfg[Cfg.EXPONENT] == 1.0 else 0.0
    # P <- F P F' + Q Ts. F is the identity but in the rows of r, r_dot and Kvsa (the
    # sub-steps'), so only those rows of F P and those columns of (F P) F' are products
    # (a third of the two full products' work; the same numbers)
    for i in range(n):
        if i == State.R or i == State.R_DOT or i == State.KVSA:
            for j in range(n):
                acc = 0.0
                for m in range(n):
                    acc += F[i, m] * P[m, j]
                tmp[i, j] = acc
        else:
            for j in range(n):
                tmp[i, j] = P[i, j]
    for i in range(n):
        for j in range(n):
            if j == State.R or j == State.R_DOT or j == State.KVSA:
                acc = 0.0
                for m in range(n):
                    acc += tmp[i, m] * F[j, m]
                P[i, j] = acc
            else:
                P[i, j] = tmp[i, j]
    _fade(P, cfg, mem, contact)
    if vf > 0.0:
        # as an acceleration error held over the interval: on r_dot and r
        g = ts * L / J
        P[State.R_DOT, State.R_DOT] += g * g * vf
        P[State.R, State.R_DOT] += 0.5 * ts * g * g * vf
        P[State.R_DOT, State.R] += 0.5 * ts * g * g * vf
        P[State.R, State.R] += 0.25 * ts * ts * g * g * vf
    qb = 1.0 + (cfg[Cfg.Q_BOOST] - 1.0) * boost_decay
    for i in range(n):
        q = qc[i] * ts
        if i == State.R_DOT:
            q = q * math.exp(mem[Mem.LOG_TN])    # the torque noise learnt (_learn_torque_noise)
        elif i == State.KW or i == State.DW:
            q = q * qb * contact
        elif i == State.WALL_REST:
            # the wall's position is a constant: its random walk is only there to let the
            # errors of the first contact's linearisation (Kw xw0 is a product, and both
            # start uncertain) out again. A steady 1e-4 m/sqrt(s) walk (stop 15) let xw0
            # follow the residuals with a lag, which looks like damping: Dw 3.8 for 2 at
            # 14 bit, Dw's interval holding the truth 0-28 % of the time; decaying, Dw
            # 2.1-2.6 as with the position known, xw0 within 0.016 mm. Decaying with the
            # boost schedule (2 s, stop 16-19) it still did so in the first 10 s: Dw's
            # interval held the truth 84-89 % of the time on two 14-bit +-1 mm motions; over
            # XW_WALK_TIME 90.8-100 %, the random rigs of benchmarks/unseen.py as covered
            q = q * math.exp(-mem[Mem.T_CONTACT] / XW_WALK_TIME) * contact
        P[i, i] += q
    # keep P exactly symmetric
    for i in range(n):
        for j in range(i + 1, n):
            s = 0.5 * (P[i, j] + P[j, i])
            P[i, j] = s
            P[j, i] = s
    return F
