"""The rig's dynamics as the filter models them (docs/model.md): the spring through play,
belt and its stop, the Kelvin-Voigt or Hunt-Crossley wall and its clip, the drives' lag, and
the estimated wall force. Accelerations come split as ``a - b r_dot`` with their partials,
for the integrator's Jacobian."""
from __future__ import annotations

import math

from numba import njit

from vss_ros.estimator.layout import Cfg, Mem, State
from vss_ros.model import spring_torque_exact

SUBSTEP_DAMPING = 0.15  # largest h (Dvsa + Dw L^2) / J of a sub-step in contact
MAX_SUBSTEPS = 64       # ... reached with at most this many sub-steps


@njit(cache=True)
def _wall_force_est(x, r, rd, L):
    """(penetration [m], unclipped Kelvin-Voigt force [N]) of the estimated wall (Kw, Dw
    taken >= 0, as the dynamics take them) at output angle ``r``, rate ``rd``."""
    delta = r * L - x[State.WALL_REST]
    kw = x[State.KW] if x[State.KW] > 0.0 else 0.0
    dw = x[State.DW] if x[State.DW] > 0.0 else 0.0
    return delta, kw * delta + dw * L * rd


@njit(cache=True)
def wall_contact(x, L):
    """1.0 when the estimated wall pulls on the output: penetration > 0 and the clipped
    force not at zero (a wall at rest with Kw = Dw = 0 counts: it has yet to be learnt)."""
    delta, f = _wall_force_est(x, x[State.R], x[State.R_DOT], L)
    return 0.0 if delta <= 0.0 or f < 0.0 else 1.0


@njit(cache=True)
def spring_accel(r, q2, kv, u2, cfg, J, dvsa, kb, belt):
    """The spring's (through play and belt) share of the output's acceleration, split as
    ``a - b r_dot``: ``a`` [rad/s^2] (spring torque and the belt damping's drive), ``b``
    [1/s] (the output's and the belt's damping), at (r, q2, Kvsa); with their partials
    ``da/dr, da/dq2, da/dKvsa, db/dKvsa`` and the spring's own deflection ``phi_s`` with
    its slopes in the deflection past the play and in Kvsa, and that slope ``dpe``."""
    phi = q2 - r
    # play (dead zone on the total deflection), spring torque through the belt
    hp = 0.5 * cfg[Cfg.PLAY]
    if phi > hp:
        pe, dpe = phi - hp, 1.0
    elif phi < -hp:
        pe, dpe = phi + hp, 1.0
    else:
        pe, dpe = 0.0, 0.0
    tau_s, dtau_dpe, dtau_dk = spring_torque_exact(kv, kb, pe, belt)
    # the spring's own deflection and its slopes in pe and Kvsa
    if belt:
        phi_s, dps_dpe, dps_dkv = pe - tau_s / kb, 1.0 - dtau_dpe / kb, -dtau_dk / kb
    else:
        phi_s, dps_dpe, dps_dkv = pe, 1.0, 0.0
    if not math.isinf(cfg[Cfg.SPRING_LIMIT]):
        # the spring's share of the total deflection reaches the limit at lt; beyond
        # it the stop stiffens the (linearised) series stiffness ke to kss
        kvp = kv if kv > 1e-9 else 1e-9
        lt = cfg[Cfg.SPRING_LIMIT] * (kvp + kb) / kb if belt else cfg[Cfg.SPRING_LIMIT]
        if abs(pe) > lt:
            if belt:
                ke, dke = kvp * kb / (kvp + kb), kb * kb / ((kvp + kb) ** 2)
            else:
                ke, dke = kv, 1.0
            kst = kv + cfg[Cfg.STOP_STIFFNESS]
            kss = kst * kb / (kst + kb) if belt else kst
            sg = 1.0 if pe > 0.0 else -1.0
            ex = pe - sg * lt
            tau_s += (kss - ke) * ex
            dtau_dpe += kss - ke
            dkss = kb * kb / ((kst + kb) ** 2) if belt else 1.0
            dlt = cfg[Cfg.SPRING_LIMIT] / kb if belt else 0.0
            dtau_dk += (dkss - dke) * ex - (kss - ke) * sg * dlt
    # belt damping seen at the output, for slow motion: Rb (Kvsa / (Kvsa + Kb))^2
    de, dde = 0.0, 0.0
    if cfg[Cfg.BELT_DAMPING] > 0.0 and dpe > 0.0:
        kvq = kv if kv > 1e-9 else 1e-9
        if belt:
            fr = kvq / (kvq + kb)
            de = cfg[Cfg.BELT_DAMPING] * fr * fr
            dde = cfg[Cfg.BELT_DAMPING] * 2.0 * fr * kb / ((kvq + kb) ** 2)
        else:
            de = cfg[Cfg.BELT_DAMPING]
    a = (tau_s + de * u2) / J
    b = (dvsa + de) / J
    return (a, b, -dtau_dpe * dpe / J, dtau_dpe * dpe / J, (dtau_dk + dde * u2) / J, dde / J,
            phi_s, dps_dpe, dps_dkv, dpe)


@njit(cache=True)
def wall_accel(r, kw, dw, xw0, c, cfg, L, J):
    """The wall's share of the output's acceleration, split as ``a - b r_dot`` (zero unless
    ``c``, in contact and not clipped): Kelvin-Voigt, or Hunt-Crossley with exponent n. The
    dynamics see a passive wall (Kw, Dw >= 0): an estimate that strays negative stays
    visible in the state but cannot make the predicted output unstable; the partials keep
    the unclamped slope so the data can pull it back. Returns (a, b, the elastic force
    [N], the force per unit r_dot [N s/rad], da/dr, da/dKw, da/dxw0, db/dr, db/dDw,
    db/dxw0)."""
    if c == 0.0:
        return 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0
    dwp = dw if dw > 0.0 else 0.0
    kwp = kw if kw > 0.0 else 0.0
    delta = r * L - xw0
    nexp = cfg[Cfg.EXPONENT]
    if nexp != 1.0:
        dn = delta ** nexp
        ddn = nexp * delta ** (nexp - 1.0)
        dmul, ddmul = dn, ddn
    else:
        dn, ddn, dmul, ddmul = delta, 1.0, 1.0, 0.0
    return (-kwp * dn * L / J, dwp * dmul * L * L / J, kwp * dn, dwp * dmul * L,
            -kwp * ddn * L * L / J, -dn * L / J, kwp * ddn * L / J,
            dwp * ddmul * L * L * L / J, dmul * L * L / J, -dwp * ddmul * L * L / J)


@njit(cache=True)
def bilinear_force_var(P, L):
    """Variance [N^2] of the Kelvin-Voigt wall force's second-order error in Kw and the
    wall's position: ``Kw (r L - xw0)`` is bilinear in them, and the product of their errors,
    which the linearised filter leaves out, has the variance ``P_KK P_xx + P_Kx^2`` (the
    Gaussian second-order filter's term ``tr(H P H P) / 2`` for that pair). At a first
    contact both are uncertain and the force pins only their product at one penetration;
    without the term the filter takes the contact's onset as knowing the place. Zero with
    the position known."""
    kw, xw = State.KW, State.WALL_REST
    return P[kw, kw] * P[xw, xw] + P[kw, xw] * P[kw, xw]


@njit(cache=True)
def wall_force_hat(x, r, rd, L, unilateral):
    """The estimate's wall force [N] at output angle ``r``, rate ``rd``."""
    delta, f = _wall_force_est(x, r, rd, L)
    if delta <= 0.0:
        return 0.0
    return 0.0 if (f < 0.0 and unilateral) else f


@njit(cache=True)
def project(old, new):
    if new >= 0.0:
        return new
    return old if old < 0.0 else 0.0


@njit(cache=True)
def drive(u, cfg, mem, out):
    """The drives over the coming interval into ``out`` = [u1, u2, e1, e2]: the (delayed)
    setpoints ``u`` in effect over it [m/s, rad/s] and the motors' velocity errors at its
    start (velocity minus setpoint), which decay with the rig's first-order lag
    ``drive_time_constant`` (the velocities kept in ``mem``, at the setpoints from the first
    sample on). ``integrator.integrate`` integrates the decaying error exactly over each
    sub-step: over sub-step j the mean velocity is
    ``u + e tau/h (1 - exp(-h/tau)) exp(-j h/tau)``."""
    if math.isnan(u[0]) or math.isnan(u[1]):
        out[0], out[1], out[2], out[3] = u[0], u[1], 0.0, 0.0
        return
    if mem[Mem.V_SET] == 0.0:
        mem[Mem.V1], mem[Mem.V2], mem[Mem.V_SET] = u[0], u[1], 1.0
    for i in range(2):
        err = mem[Mem.V1 + i] - u[i]
        out[i] = u[i]
        out[2 + i] = err
        mem[Mem.V1 + i] = u[i] + err * cfg[Cfg.DRIVE_DECAY]
