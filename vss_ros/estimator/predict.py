"""The filter's prediction from t(k) to t(k+1): the watchers of the data, the rig's
dynamics with their Jacobian (``integrator``), the update law, and P <- F P F' + Q Ts
(docs/model.md, the estimator's prediction)."""
from __future__ import annotations

import math

from numba import njit
import numpy as np

from vss_ros.estimator.absence import watch_absence
from vss_ros.estimator.change import watch_change
from vss_ros.estimator.contact import watch_contact
from vss_ros.estimator.dynamics import (
    bilinear_force_var,
    MAX_SUBSTEPS,
    project,
    SUBSTEP_DAMPING,
    wall_contact,
)
from vss_ros.estimator.glr import glr_predict, glr_watch
from vss_ros.estimator.integrator import integrate
from vss_ros.estimator.layout import Cfg, Mem, N_STATES, State
from vss_ros.model import P_DVSA, P_J, P_LEVER

XW_WALK_TIME = 1.0      # [s] in contact over which the wall place's random walk decays


@njit(cache=True)
def _contact_now(x, cfg, mem, L):
    """1.0 when the wall in the model acts on the output at the prior (``wall_contact``)."""
    if mem[Mem.FOUND] == 0.0:
        return 0.0
    if cfg[Cfg.UNILATERAL] > 0.0:
        return wall_contact(x, L)
    return 1.0 if x[State.R] * L - x[State.WALL_REST] > 0.0 else 0.0


@njit(cache=True)
def _update_law(x, ul, cfg, boost_decay, L):
    """Kw, Dw moved by the update law (docs/model.md, after Grioli and Bicchi) from the SVF's
    ``ul = [T_w_dot, r_dot, r_ddot, q2_dot, q2_ddot, ...]``. The regressors are r_dot,
    r_ddot, or their instruments q2_dot, q2_ddot: T_w_dot contains -Kvsa_eff r_dot, so a
    noisy SVF r_dot biases e r_dot (errors in variables), which the motor-side rates do not
    carry. The step is normalised (stable for any alpha) and projected onto Kw, Dw >= 0. The
    law enters as a known input: its dependence on Kw, Dw is left out of F (kept in, it
    shrinks P as if it brought information)."""
    ts = cfg[Cfg.TS]
    ab = 1.0 + (cfg[Cfg.ALPHA_BOOST] - 1.0) * boost_decay
    ak, ad = cfg[Cfg.ALPHA_K] * ab, cfg[Cfg.ALPHA_D] * ab
    tdot, rd_s, rdd_s = ul[0], ul[1], ul[2]
    if cfg[Cfg.INSTRUMENT] > 0.0:
        pk, pd = ul[3], ul[4]
    else:
        pk, pd = rd_s, rdd_s
    kw, dw = x[State.KW], x[State.DW]
    L2 = L * L
    e = tdot - L2 * (kw * rd_s + dw * rdd_s)
    norm = 1.0 + ts * L2 * (ak * abs(pk * rd_s) + ad * abs(pd * rdd_s))
    gk, gd = ts * ak / norm, ts * ad / norm
    x[State.KW] = project(kw, kw + gk * e * pk)
    x[State.DW] = project(dw, dw + gd * e * pd)


@njit(cache=True)
def _propagate(P, F, tmp):
    """P <- F P F'. F is the identity but in the rows of r, r_dot and Kvsa, so only those
    rows of F P and those columns of (F P) F' are products (the same numbers)."""
    n = P.shape[0]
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


@njit(cache=True)
def _add_process_noise(P, qc, cfg, mem, contact, boost_decay):
    """P += Q Ts: the torque noise as learnt (``noise.learn_torque_noise``), Kw and Dw only
    in contact and boosted after a (re)start, the wall place's random walk decaying over
    XW_WALK_TIME in contact (it only lets the first contact's linearisation errors out:
    the place is a constant); then P made exactly symmetric."""
    ts = cfg[Cfg.TS]
    n = P.shape[0]
    qb = 1.0 + (cfg[Cfg.Q_BOOST] - 1.0) * boost_decay
    for i in range(n):
        q = qc[i] * ts
        if i == State.R_DOT:
            q = q * math.exp(mem[Mem.LOG_TN])
        elif i == State.KW or i == State.DW:
            q = q * qb * contact
        elif i == State.WALL_REST:
            q = q * math.exp(-mem[Mem.T_CONTACT] / XW_WALK_TIME) * contact
        P[i, i] += q
    for i in range(n):
        for j in range(i + 1, n):
            s = 0.5 * (P[i, j] + P[j, i])
            P[i, j] = s
            P[j, i] = s


@njit(cache=True)
def ekf_predict(x, P, u, ul, cfg, phys, qc, mem, buf):
    """Predict from t(k) to t(k+1) in place; returns F.

    ``u = [u1, u2, e1, e2]``: the drives' setpoints in effect over the interval [m/s,
    rad/s] and their velocity errors at its start (``dynamics.drive``), ``ul`` the
    update-law inputs from the SVF (NaN: update law off this step;
    ``update_law.wall_torque_rate``), ``qc`` the continuous process-noise densities
    (``config.process_noise``), ``mem`` the kernels' memory and ``buf`` the contact
    detector's history.
    """
    watch_contact(x, P, ul, cfg, phys, mem, buf)
    watch_change(x, P, ul, cfg, phys, mem)
    watch_absence(x, P, ul, cfg, phys, mem)
    glr_watch(x, P, cfg, mem)
    n = N_STATES
    ts = cfg[Cfg.TS]
    J, dvsa, L = phys[P_J], phys[P_DVSA], phys[P_LEVER]
    contact = _contact_now(x, cfg, mem, L)
    mem[Mem.CONTACT] = contact
    # sub-steps: the configured number, or more while a stiff damper is in contact, so that
    # h (Dvsa + Dw L^2) / J <= SUBSTEP_DAMPING (the implicit damping's decay stays exact)
    nsub = int(cfg[Cfg.SUBSTEPS])
    if contact > 0.0:
        rate = (dvsa + max(x[State.DW], 0.0) * L * L) / J
        nsub = max(nsub, min(int(math.ceil(ts * rate / SUBSTEP_DAMPING)), MAX_SUBSTEPS))
    F = np.eye(n)
    integrate(x, u, cfg, phys, mem[Mem.FOUND] > 0.0, cfg[Cfg.UNILATERAL] > 0.0, nsub, F,
              np.zeros(n), np.empty(4), np.empty(6), np.empty((3, n)))
    glr_predict(mem, F)
    # wall parameters: update law (frozen out of contact)
    boost_decay = math.exp(-mem[Mem.T_CONTACT] / cfg[Cfg.SCHEDULE_TAU])
    if contact > 0.0:
        mem[Mem.T_CONTACT] += ts
        if not math.isnan(ul[0]):
            _update_law(x, ul, cfg, boost_decay, L)
    # the wall force's second-order error, from the prior (before P is propagated)
    vf = bilinear_force_var(P, L) if contact > 0.0 and cfg[Cfg.EXPONENT] == 1.0 else 0.0
    _propagate(P, F, np.empty((n, n)))
    if vf > 0.0:
        # as an acceleration error held over the interval: on r_dot and r
        g = ts * L / J
        P[State.R_DOT, State.R_DOT] += g * g * vf
        P[State.R, State.R_DOT] += 0.5 * ts * g * g * vf
        P[State.R_DOT, State.R] += 0.5 * ts * g * g * vf
        P[State.R, State.R] += 0.25 * ts * ts * g * g * vf
    _add_process_noise(P, qc, cfg, mem, contact, boost_decay)
    return F
