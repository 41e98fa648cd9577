"""The plant's output blocks (docs/model.md §1): belt, play, spring, wall, friction and sensor
delay driven by the motor positions, shared by the plant simulation and the discrepancy analysis.

``output_response`` is the model side of the output error ``vss analyze`` minimises;
``output_step`` is the output's integration step that the simulator's ``mech_step`` also
takes, so the analysis fits the very physics the simulator runs. The mechanical state's
layout (``S_*``), the plant constants (``plant_constants``) and the ground-truth channel
names (``TRUTH_NAMES``, ``GROUND_TRUTH_NAMES``: the ``ground_truth`` topic) live here too.
"""
from __future__ import annotations

import math

from numba import njit
import numpy as np

from vss_ros.effects import E_BACKLASH, E_COULOMB, E_DELAY, E_FRAME, E_HC, E_KSTOP, E_LIMIT, E_RB
from vss_ros.model import (
    dead_zone,
    P_DVSA,
    P_J,
    P_K,
    P_KB,
    P_L,
    P_LEVER,
    series_deflection,
    spring_torque_limited,
    wall_force,
    zero_deflection_stiffness,
)
from vss_ros.rig import Rig

# mechanical state
S_Q1, S_Q2, S_V1, S_V2, S_R, S_RD, S_STRETCH, S_PHI = range(8)
N_S = 8
# extra plant constants appended to the physics vector
X_TAU_D, X_Q1MIN, X_Q1MAX = 7, 8, 9
TRUTH_NAMES = ('r', 'r_dot', 'q1', 'q2', 'q2s', 'phi', 'kvsa', 'kvsa_eff', 'tau_s',
               'wall_force', 'contact')
N_TRUTH = len(TRUTH_NAMES)
# the ground_truth topic: the state's truth and the wall in effect (``Wall.array``)
GROUND_TRUTH_NAMES = (*TRUTH_NAMES, 'kw', 'dw', 'wall_rest')


def plant_constants(rig: Rig) -> np.ndarray:
    """The rig's physics vector (``model.P_*``) with the drive lag and q1's travel
    (``X_*``)."""
    return np.concatenate([rig.physics_array(),
                           [rig.drive_time_constant, rig.q1_min, rig.q1_max]])



@njit(cache=True)
def _output_torque(s, r, rd, q2, k0, p, eff, wall, rb_dt, commit):
    """Net torque on the output [Nm] without dry friction, at output state (r, rd)."""
    phi = series_deflection(q2 - r, k0, p[P_KB], 0.5 * eff[E_BACKLASH], rb_dt,
                            s[S_STRETCH], eff[E_LIMIT], eff[E_KSTOP])
    if commit:
        s[S_STRETCH] = dead_zone(q2 - r - phi, 0.5 * eff[E_BACKLASH])
        s[S_PHI] = phi
    tau_s = spring_torque_limited(k0, phi, eff[E_LIMIT], eff[E_KSTOP])
    L = p[P_LEVER]
    fw = wall_force(r * L - wall[2], L * rd, wall[0], wall[1], eff[E_HC])
    return tau_s - (p[P_DVSA] + eff[E_FRAME]) * rd - fw * L


@njit(cache=True)
def _kick(rd, impulse, friction_impulse):
    """Velocity after a torque impulse [rad/s], with implicit stick-slip dry friction."""
    v = rd + impulse
    if friction_impulse > 0.0:
        if abs(v) <= friction_impulse:
            return 0.0
        return v - friction_impulse if v > 0.0 else v + friction_impulse
    return v


@njit(cache=True)
def output_step(s, k0, q2_old, p, eff, wall, dt):
    """The output's Verlet step over ``dt`` while q2 moves from ``q2_old`` to ``s[S_Q2]``.

    The damping (the output's, the frame's and the wall's) is split trapezoidally: at the
    start velocity in the first half kick, at the end velocity (implicit) in the second,
    which makes it second order too. Taken at the half-step velocity in the second kick it
    lagged the position by a quarter step, which a brisk motion against a stiff damper reads
    as stiffness: Kw +0.6 % at Dw 108 N s/m, 1.8 Hz, 0.25 ms steps.
    """
    rb_dt = eff[E_RB] / dt
    J = p[P_J]
    c = 0.5 * dt / J
    hf = c * eff[E_COULOMB]
    r = s[S_R]
    tau0 = _output_torque(s, r, s[S_RD], q2_old, k0, p, eff, wall, rb_dt, False)
    rd_half = _kick(s[S_RD], c * tau0, hf)
    r_new = r + dt * rd_half
    # the torque at the end but its damping: affine in the end velocity, solved for it
    tau1 = _output_torque(s, r_new, 0.0, s[S_Q2], k0, p, eff, wall, rb_dt, True)
    L = p[P_LEVER]
    damp = p[P_DVSA] + eff[E_FRAME]
    delta = r_new * L - wall[2]
    dw = 0.0
    if delta > 0.0:
        dw = wall[1] * L * (1.0 if eff[E_HC] == 1.0 else delta ** eff[E_HC])  # [N s/rad]
    den = 1.0 + c * (damp + dw * L)
    rd = (rd_half + c * tau1) / den
    if dw > 0.0:
        fe = wall_force(delta, 0.0, wall[0], wall[1], eff[E_HC])
        if fe + dw * rd < 0.0:
            # the string cannot push: clipped at the end velocity, the output moves free
            den = 1.0 + c * damp
            rd = (rd_half + c * (tau1 + fe * L)) / den
    s[S_RD] = _kick(rd, 0.0, hf / den)
    s[S_R] = r_new


@njit(cache=True)
def output_response(q1, q2, r0, ts, sub, p, eff, wall):
    """Output angle the encoder would read [rad] when q1, q2 follow the measured samples.

    The measured motor positions drive the same output blocks as the plant (belt, play,
    spring, wall, friction), linearly interpolated between samples; the reading lags by the
    sensor delay. Starts at rest at ``r0``. This is the model side of the output error that
    ``vss analyze`` minimises.
    """
    n = q1.shape[0]
    dt = ts / sub
    s = np.zeros(N_S)
    s[S_Q1], s[S_Q2], s[S_R] = q1[0], q2[0], r0
    nd = eff[E_DELAY] / dt
    steps_delay = int(math.floor(nd))
    frac = nd - steps_delay
    nhist = steps_delay + 3
    hist = np.full(nhist, r0)
    head = 0
    out = np.empty(n)
    for k in range(n):
        if steps_delay == 0 and frac == 0.0:
            out[k] = s[S_R]
        else:
            out[k] = ((1.0 - frac) * hist[(head - steps_delay) % nhist]
                      + frac * hist[(head - steps_delay - 1) % nhist])
        if k == n - 1:
            break
        k0a = zero_deflection_stiffness(q1[k], p[P_K], p[P_L])
        k0b = zero_deflection_stiffness(q1[k + 1], p[P_K], p[P_L])
        for j in range(sub):
            a = (j + 1.0) / sub
            q2_old = s[S_Q2]
            s[S_Q2] = q2[k] + a * (q2[k + 1] - q2[k])
            s[S_Q1] = q1[k] + a * (q1[k + 1] - q1[k])
            output_step(s, k0a + a * (k0b - k0a), q2_old, p, eff, wall, dt)
            head = (head + 1) % nhist
            hist[head] = s[S_R]
    return out
