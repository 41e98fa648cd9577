"""The rig's motion controller: two PI loops producing velocity setpoints.

q1 follows the pivot position that gives the Kvsa reference (``q1_for_stiffness``); q2
follows a motion profile with velocity feed-forward. Output ``u = [u1 (m/s), u2 (rad/s)]``
saturated to the drive limits. The integrators stop integrating while the output saturates
(anti-windup: the report's runaway after a communication loss came from a wound-up integral).
"""
from __future__ import annotations

from dataclasses import dataclass

from numba import njit
import numpy as np

from vss_ros.model import q1_for_stiffness
from vss_ros.rig import Rig


@dataclass(frozen=True)
class ControllerGains:
    """PI gains and drive limits."""

    kp1: float = 20.0      # [1/s]
    ki1: float = 50.0      # [1/s^2]
    kp2: float = 30.0      # [1/s]
    ki2: float = 100.0     # [1/s^2]
    u1_max: float = 0.02   # [m/s]
    u2_max: float = 5.0    # [rad/s]

    def array(self) -> np.ndarray:
        return np.array([self.kp1, self.ki1, self.kp2, self.ki2, self.u1_max, self.u2_max])


def q1_reference(rig: Rig, kvsa_reference: float) -> float:
    """Pivot position [m] for a zero-deflection stiffness ``kvsa_reference`` [Nm/rad]."""
    if not kvsa_reference > 0.0:
        raise ValueError(f'kvsa_reference must be > 0 Nm/rad, got {kvsa_reference!r}')
    q1 = q1_for_stiffness(kvsa_reference, rig.spring_stiffness, rig.pivot_travel)
    return min(max(q1, rig.q1_min), rig.q1_max)


@njit(cache=True)
def controller_step(integ, ref, meas, gains, ts):
    """One controller sample; ``integ`` (2) integrator states updated in place.

    ref = [q1_ref, q2_ref, q2_ref_dot], meas = [q1, q2] (encoder readings).
    """
    u = np.empty(2)
    e1 = ref[0] - meas[0]
    e2 = ref[1] - meas[1]
    v1 = gains[0] * e1 + gains[1] * (integ[0] + e1 * ts)
    v2 = ref[2] + gains[2] * e2 + gains[3] * (integ[1] + e2 * ts)
    if abs(v1) < gains[4]:
        integ[0] += e1 * ts
    if abs(v2) < gains[5]:
        integ[1] += e2 * ts
    u[0] = min(max(v1, -gains[4]), gains[4])
    u[1] = min(max(v2, -gains[5]), gains[5])
    return u
