"""Rig physics (docs/model.md §1.1-1.4): the actuator spring, the belt in series, the wall.

Every function is compiled with numba (``cache=True``) so that the plant simulation and the
estimator kernels can call them; they also work on plain floats from Python.

Parameter vector ``phys`` (from ``Rig.physics_array``), indices ``P_*``:
``[k, l, J, Dvsa, Kb, L, xw0]`` in SI units.

Which torque form is used where
-------------------------------
- The plant simulation uses the exact spring torque ``tau_s = K0/2 sin(2 phi)`` solved in
  series with the belt (``series_deflection``).
- The estimator's dynamics and the wall torque its detectors measure (``T_w``) use the
  exact torque through its state Kvsa (``spring_torque_exact``: ``Kvsa tan(2 phi_s) / 2``
  with ``phi_s`` the spring's own deflection, solved in series with the belt), and Kvsa is
  measured and propagated at ``phi_s`` (``K0 cos(2 phi_s)``); the update law keeps the
  report's linearised ``Kvsa_eff * (q2 - r)`` (docs/model.md §2.3). At phi = 0.1 rad the two torque
  forms differ by 0.7 %. With the linearised torque and Kvsa read at the total ``q2 - r``
  (the belt's stretch taken for the spring's: 0.35 % low at 0.058 rad), a
  damping-dominated wall (Dw 500 N s/m) came out 0.4 % low, 13 sd (README, "The exact
  spring torque").
"""
from __future__ import annotations

import math

from numba import njit

P_K, P_L, P_J, P_DVSA, P_KB, P_LEVER, P_XW0 = range(7)


@njit(cache=True)
def zero_deflection_stiffness(q1: float, k: float, lp: float) -> float:
    """K0(q1) = 2 k l^2 ((l - q1) / q1)^2 [Nm/rad]; q1, l = lp in m, k in N/m."""
    a = (lp - q1) / q1
    return 2.0 * k * lp * lp * a * a


@njit(cache=True)
def dk0_dq1(q1: float, k: float, lp: float) -> float:
    """dK0/dq1 = 2 k l^3 (2/q1^2 - 2 l/q1^3) [Nm/rad/m]."""
    return 2.0 * k * lp ** 3 * (2.0 / q1 ** 2 - 2.0 * lp / q1 ** 3)


@njit(cache=True)
def d2k0_dq1(q1: float, k: float, lp: float) -> float:
    """d2K0/dq1^2 = 2 k l^3 (-4/q1^3 + 6 l/q1^4) [Nm/rad/m^2]."""
    return 2.0 * k * lp ** 3 * (-4.0 / q1 ** 3 + 6.0 * lp / q1 ** 4)


@njit(cache=True)
def q1_for_stiffness(k0: float, k: float, lp: float) -> float:
    """Inverse of ``zero_deflection_stiffness``: the pivot position [m] giving K0."""
    return lp / (1.0 + math.sqrt(k0 / (2.0 * k * lp * lp)))


@njit(cache=True)
def kvsa(q1: float, phi: float, k: float, lp: float) -> float:
    """Apparent output stiffness Kvsa = K0 cos(2 phi) [Nm/rad] (report eq. 22)."""
    return zero_deflection_stiffness(q1, k, lp) * math.cos(2.0 * phi)


@njit(cache=True)
def spring_torque(k0: float, phi: float) -> float:
    """Exact spring torque on the output, tau_s = K0/2 sin(2 phi) [Nm]."""
    return 0.5 * k0 * math.sin(2.0 * phi)


@njit(cache=True)
def kvsa_partials(q1: float, q2: float, r: float, k: float, lp: float):
    """(dKvsa/dq1, dKvsa/dq2, dKvsa/dr) for phi = q2 - r (docs/model.md §1.1, correct forms)."""
    phi = q2 - r
    k0 = zero_deflection_stiffness(q1, k, lp)
    c = math.cos(2.0 * phi)
    s = math.sin(2.0 * phi)
    return dk0_dq1(q1, k, lp) * c, -2.0 * k0 * s, 2.0 * k0 * s


@njit(cache=True)
def series_stiffness(kv: float, kb: float) -> float:
    """Kvsa_eff = Kvsa Kb / (Kvsa + Kb): actuator spring in series with the belt."""
    return kv * kb / (kv + kb)


@njit(cache=True)
def spring_deflection(d: float, k0: float, kb: float, belt: bool) -> float:
    """The spring's own deflection phi_s [rad] for the total ``d = q2 - r``: solved in
    series with the belt (``series_deflection``, no play, no belt damping, no stop), or
    ``d`` itself without it."""
    return series_deflection(d, k0, kb, 0.0, 0.0, 0.0, math.inf, 0.0) if belt else d


@njit(cache=True)
def spring_torque_exact(kv: float, kb: float, phi: float, belt: bool):
    """Spring torque [Nm] on the output for deflection ``phi = q2 - r`` [rad], given the
    apparent stiffness ``kv = K0 cos(2 phi_s)`` [Nm/rad] at the spring's own deflection
    ``phi_s``; and its partials in ``phi`` and ``kv``.

    The exact ``K0/2 sin(2 phi_s) = kv tan(2 phi_s) / 2``. With the belt in series (a
    massless node: ``Kb (phi - phi_s)`` is the same torque) ``phi_s`` solves
    ``kv tan(2 phi_s) / 2 = Kb (phi - phi_s)`` (Newton from the linear split; the partials
    by the implicit function theorem); without it ``phi_s = phi``. For small deflections
    it is the linearised ``Kvsa_eff phi`` times 1 + (4/3) phi_s^2 + ...
    """
    if not belt:
        t = math.tan(2.0 * phi)
        return 0.5 * kv * t, kv * (1.0 + t * t), 0.5 * t
    kvp = kv if kv > 1e-9 else 1e-9
    ps = phi * kb / (kvp + kb)
    for _ in range(4):
        t = math.tan(2.0 * ps)
        g = 0.5 * kvp * t - kb * (phi - ps)
        ps -= g / (kvp * (1.0 + t * t) + kb)
    t = math.tan(2.0 * ps)
    dg = kvp * (1.0 + t * t) + kb
    dps_dphi = kb / dg
    dps_dkv = -0.5 * t / dg
    return kb * (phi - ps), kb * (1.0 - dps_dphi), -kb * dps_dkv


@njit(cache=True)
def dead_zone(x: float, half_width: float) -> float:
    """Backlash element: zero inside +-half_width, shifted identity outside."""
    if x > half_width:
        return x - half_width
    if x < -half_width:
        return x + half_width
    return 0.0


@njit(cache=True)
def spring_torque_limited(k0: float, phi: float, limit: float, k_stop: float) -> float:
    """Spring torque with a stiff end stop beyond ``abs(phi) > limit`` (spring_saturation).

    The compressed spring bottoms out on its own windings and becomes a near-rigid bar of
    stiffness ``k_stop`` [Nm/rad]; ``limit = inf`` disables it.
    """
    tau = 0.5 * k0 * math.sin(2.0 * phi)
    if phi > limit:
        tau += k_stop * (phi - limit)
    elif phi < -limit:
        tau += k_stop * (phi + limit)
    return tau


@njit(cache=True)
def series_deflection(d: float, k0: float, kb: float, half_play: float, rb_dt: float,
                      s_prev: float, limit: float, k_stop: float) -> float:
    """Spring deflection phi [rad] of the chain motor-2 -> play -> belt -> spring -> output.

    The belt node is massless, so the belt force equals the spring torque:
    ``Kb s + Rb (s - s_prev)/dt = tau_s(phi)`` with belt stretch ``s = dz(d - phi)``,
    ``d = q2 - r`` the total deflection and ``dz`` the play (dead zone). Backward Euler on
    the belt damping keeps it stable for any Rb. Solved by safeguarded Newton iteration.

    Parameters
    ----------
    d : total deflection q2 - r [rad].
    k0 : zero-deflection spring stiffness [Nm/rad].
    kb : belt stiffness [Nm/rad]; ``inf`` means a rigid belt.
    half_play : half the backlash width [rad].
    rb_dt : belt damping divided by the time step, Rb/dt [Nm/rad].
    s_prev : belt stretch at the previous step [rad].
    limit, k_stop : spring end stop (see ``spring_torque_limited``).
    """
    if math.isinf(kb):
        x = dead_zone(d, half_play)
        return x
    ke = kb + rb_dt
    # the residual g(phi) = ke*dz(d - phi) - rb_dt*s_prev - tau(phi) is decreasing in phi
    # (for |phi| < pi/4), so a bracketed Newton iteration converges from the linear guess.
    lo, hi = -math.pi / 4.0, math.pi / 4.0
    phi = (ke * dead_zone(d, half_play) - rb_dt * s_prev) / (ke + k0)
    for _ in range(30):
        s = dead_zone(d - phi, half_play)
        g = ke * s - rb_dt * s_prev - spring_torque_limited(k0, phi, limit, k_stop)
        dg = -k0 * math.cos(2.0 * phi)
        if abs(phi) > limit:
            dg -= k_stop
        if s != 0.0:
            dg -= ke
        if g > 0.0:
            lo = phi
        else:
            hi = phi
        if abs(g) < 1e-13 * (1.0 + ke):
            break
        step = -g / dg
        new = phi + step
        if new <= lo or new >= hi:
            new = 0.5 * (lo + hi)
        if abs(new - phi) < 1e-15:
            phi = new
            break
        phi = new
    return phi


@njit(cache=True)
def wall_force(delta: float, delta_dot: float, kw: float, dw: float, exponent: float) -> float:
    """Wall force [N] on a string-attached spring (it can only pull).

    Kelvin-Voigt (``exponent = 1``): ``F = Kw delta + Dw delta_dot``; Hunt-Crossley:
    ``F = Kw delta^n + Dw delta^n delta_dot`` (here Dw plays lambda). Zero out of contact
    (``delta <= 0``) and never negative. ``delta`` [m], ``delta_dot`` [m/s].
    """
    if delta <= 0.0:
        return 0.0
    if exponent == 1.0:
        f = kw * delta + dw * delta_dot
    else:
        dn = delta ** exponent
        f = kw * dn + dw * dn * delta_dot
    return f if f > 0.0 else 0.0
