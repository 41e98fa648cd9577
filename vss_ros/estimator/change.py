"""The wall torque's residual in contact and its noise (docs/estimator.md §5.1).

The residual ``e = T_w - L F_hat`` compares the wall torque measured through the SVF with
the torque the current estimate gives for the same SVF-filtered r, r_dot (both carry the
filter's delay). Its noise RMS, learnt where the residual is within ``change_threshold`` of
its spread, is the level the absence test (``absence.watch_absence``) compares a wall's
largest torque with. Changes themselves are the change bank's (``glr.py``).
"""
from __future__ import annotations

import math

from numba import njit

from vss_ros.estimator.dynamics import wall_force_hat
from vss_ros.estimator.layout import Cfg, Mem, State
from vss_ros.model import P_LEVER

NOISE_TIME = 5.0        # [s] time constant of the residual's variance once learnt


@njit(cache=True)
def _residual_spread(x, P, rs, rd, t_hat, cfg, mem, L):
    """The residual's sd [Nm]: the learnt noise and the estimate's share g P g' (g the
    torque's slopes in Kw, Dw, xw0), at least ``change_floor`` of the wall torque."""
    S = State
    g1, g2, g3 = L * (rs * L - x[S.WALL_REST]), L * L * rd, -L * max(x[S.KW], 0.0)
    if t_hat == 0.0:
        g1, g2, g3 = 0.0, 0.0, 0.0
    var_p = (g1 * g1 * P[S.KW, S.KW] + g2 * g2 * P[S.DW, S.DW]
             + g3 * g3 * P[S.WALL_REST, S.WALL_REST]
             + 2.0 * (g1 * g2 * P[S.KW, S.DW] + g1 * g3 * P[S.KW, S.WALL_REST]
                      + g2 * g3 * P[S.DW, S.WALL_REST]))
    return max(math.sqrt(mem[Mem.RESID_VAR] + max(var_p, 0.0)),
               cfg[Cfg.CHANGE_FLOOR] * abs(t_hat))


@njit(cache=True)
def watch_change(x, P, ul, cfg, phys, mem):
    """One sample of the residual's noise in contact; ``ul``: the update-law inputs (the
    SVF's wall torque ``ul[5]`` [Nm], r ``ul[6]`` [rad], r_dot ``ul[1]`` [rad/s]). Learnt as
    a plain mean over the first second once ``change_warmup`` s in contact have passed since
    a (re)start, then slowly (NOISE_TIME) and gated; kept over restarts (the rig's noise
    does not change with the wall)."""
    if mem[Mem.CONTACT] == 0.0 or math.isnan(ul[5]):
        return
    n_learn = 1.0 / cfg[Cfg.TS]
    if mem[Mem.RESID_N] < n_learn and mem[Mem.T_CONTACT] < cfg[Cfg.CHANGE_WARMUP]:
        mem[Mem.RESID_N] = 0.0
        mem[Mem.RESID_VAR] = 0.0
        return
    L = phys[P_LEVER]
    rs, rd = ul[6], ul[1]
    t_hat = L * wall_force_hat(x, rs, rd, L, cfg[Cfg.UNILATERAL] > 0.0)
    e = ul[5] - t_hat
    if mem[Mem.RESID_N] < n_learn:
        mem[Mem.RESID_N] += 1.0
        mem[Mem.RESID_VAR] += (e * e - mem[Mem.RESID_VAR]) / mem[Mem.RESID_N]
        return
    if abs(e) <= cfg[Cfg.CHANGE_Z] * _residual_spread(x, P, rs, rd, t_hat, cfg, mem, L):
        mem[Mem.RESID_VAR] += (e * e - mem[Mem.RESID_VAR]) * cfg[Cfg.TS] / NOISE_TIME


@njit(cache=True)
def request_change_rerun(mem, cfg, run):
    """Ask ``step.ekf_step`` to re-learn the wall from where it came (a gone wall back):
    ``run`` samples found it, and the SVF's delay lies before them (``rerun.rerun_changed``)."""
    mem[Mem.REWIND] = -(run + math.ceil(cfg[Cfg.SVF_DELAY] / cfg[Cfg.TS]))
