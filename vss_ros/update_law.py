"""Update law after Grioli and Bicchi (docs/model.md §2.3): the wall torque rate from actuator
signals.

``T_w = Kvsa (q2 - r) - Dvsa r_dot - J r_ddot`` is the wall torque seen from the actuator;
its rate, built from SVF outputs only (all channels pass the same filter, so they carry the
same delay), is compared with the rate the wall estimate predicts,
``T_w_dot_hat = L^2 (Kw r_dot + Dw r_ddot)``. With ``e = T_w_dot - T_w_dot_hat``:
``Kw_dot = alpha_k e r_dot`` and ``Dw_dot = alpha_d e r_ddot``.
"""
from __future__ import annotations

import math

from numba import njit
import numpy as np

from vss_ros.model import (
    dk0_dq1,
    P_DVSA,
    P_J,
    P_K,
    P_KB,
    P_L,
    series_stiffness,
    spring_deflection,
    spring_torque,
    zero_deflection_stiffness,
)

N_UL = 7


@njit(cache=True)
def wall_torque_rate(svf: np.ndarray, phys: np.ndarray, belt: bool) -> np.ndarray:
    """UL inputs ``[T_w_dot, r_dot, r_ddot, q2_dot, q2_ddot, T_w, r]`` from SVF states.

    q2_dot, q2_ddot are the instruments of the instrumental-variable form of the law (see
    ``estimator.predict``): clean signals in phase with r_dot, r_ddot. ``T_w`` [Nm] (the wall
    torque itself) and the filtered ``r`` [rad] feed the contact detector (``ekf``); both
    carry the SVF's delay, so they are aligned with each other.

    Parameters
    ----------
    svf : (4, 3) SVF states, columns ``r, q1, q2``, rows value and derivatives 1..3
          (SI: rad, m, rad and per second powers).
    phys : rig physics vector (``model.P_*``).
    belt : use Kvsa_eff (belt anticipation) instead of Kvsa.
    """
    k, lp, J, dvsa, kb = phys[P_K], phys[P_L], phys[P_J], phys[P_DVSA], phys[P_KB]
    r, rd, rdd, rddd = svf[0, 0], svf[1, 0], svf[2, 0], svf[3, 0]
    q1, q1d = svf[0, 1], svf[1, 1]
    q2, q2d = svf[0, 2], svf[1, 2]
    phi = q2 - r
    k0 = zero_deflection_stiffness(q1, k, lp)
    c, s = math.cos(2.0 * phi), math.sin(2.0 * phi)
    kv = k0 * c
    kv_dot = dk0_dq1(q1, k, lp) * c * q1d - 2.0 * k0 * s * (q2d - rd)
    if belt:
        ke = series_stiffness(kv, kb)
        ke_dot = kb * kb / ((kv + kb) ** 2) * kv_dot
    else:
        ke, ke_dot = kv, kv_dot
    out = np.empty(N_UL)
    out[0] = ke_dot * phi + ke * (q2d - rd) - dvsa * rdd - J * rddd
    out[1] = rd
    out[2] = rdd
    out[3] = q2d
    out[4] = svf[2, 2]
    # the wall torque itself (for the detectors) in the exact form the estimator's dynamics
    # use (model.spring_torque_exact), at the spring's own deflection
    out[5] = spring_torque(k0, spring_deflection(phi, k0, kb, belt)) - dvsa * rd - J * rdd
    out[6] = r
    return out
