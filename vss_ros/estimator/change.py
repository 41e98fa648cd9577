"""Wall change detection in contact (docs/estimator.md, change handling).

The residual ``e = T_w - L F_hat`` compares the wall torque measured through the SVF with
the torque the current estimate gives for the same SVF-filtered r, r_dot (both carry the
filter's delay). A converged filter's residual changes sign with the noise; a wrong wall's
does not. Two tests call a change: the *run test* (beyond ``change_threshold`` RMS on one
side for ``change_time`` s, the run held while beyond CHANGE_HOLD of the bound) and the
*averaged test* (the residual averaged over CHANGE_WINDOW s in contact, weighted by
independent samples, beyond CHANGE_Z_MEAN of its sd) for changes too small to show on every
sample. A change is learnt afresh from its likeliest sample (``rerun.rerun_changed``);
until the averaged test is sure, Kw's interval is held to the Kw the average implies.
"""
from __future__ import annotations

import math

from numba import njit

from vss_ros.estimator.contact import steps_crossed
from vss_ros.estimator.dynamics import wall_force_hat
from vss_ros.estimator.kalman import scale_state
from vss_ros.estimator.layout import Cfg, Mem, State, Z95
from vss_ros.model import P_LEVER

CHANGE_HOLD = 0.75      # a run goes on while beyond this share of its bound
CHANGE_WINDOW = 1.0     # [s] in contact the residual is also averaged over
CHANGE_Z_MEAN = 4.0     # ... a change when that average is beyond this many of its sd
CHANGE_Z_WIDEN = 2.0    # ... Kw's interval held to the Kw it implies beyond this many
CHANGE_WIDEN_MIN = 0.05  # ... and beyond this share of the wall torque
QUIET_BEFORE = 2.0      # ... after it was within CHANGE_Z_WIDEN for this long [s] in contact
NOISE_TIME = 5.0        # [s] time constant of the residual's variance once learnt


@njit(cache=True)
def _residual_spread(x, P, rs, rd, t_hat, cfg, mem, L):
    """(var_p, sd): the estimate's share of the residual's variance [Nm^2], g P g' with g
    the torque's slopes in Kw, Dw, xw0, and the residual's sd [Nm] with the learnt noise,
    at least ``change_floor`` of the wall torque. No estimate's share while a fading
    episode widens Kw, Dw on a settled wall: that width is the change's symptom."""
    S = State
    g1, g2, g3 = L * (rs * L - x[S.WALL_REST]), L * L * rd, -L * max(x[S.KW], 0.0)
    if t_hat == 0.0 or (mem[Mem.FADED] > 0.0 and mem[Mem.T_CONTACT] > cfg[Cfg.CHANGE_WARMUP]):
        g1, g2, g3 = 0.0, 0.0, 0.0
    var_p = (g1 * g1 * P[S.KW, S.KW] + g2 * g2 * P[S.DW, S.DW]
             + g3 * g3 * P[S.WALL_REST, S.WALL_REST]
             + 2.0 * (g1 * g2 * P[S.KW, S.DW] + g1 * g3 * P[S.KW, S.WALL_REST]
                      + g2 * g3 * P[S.DW, S.WALL_REST]))
    sd = max(math.sqrt(mem[Mem.RESID_VAR] + max(var_p, 0.0)),
             cfg[Cfg.CHANGE_FLOOR] * abs(t_hat))
    return var_p, sd


@njit(cache=True)
def _averaged_change(e, sd, zm, cfg, mem):
    """Whether the averaged test calls a change: ``zm`` beyond CHANGE_Z_MEAN for twice
    ``change_time``, where the run test has not (no run on, this sample within its bound),
    not within the warm-up of a (re)start. The change lies somewhere in the window: the
    wall is learnt afresh from the record's oldest sample of it."""
    mem[Mem.MEAN_RUN] = mem[Mem.MEAN_RUN] + 1.0 if zm > CHANGE_Z_MEAN else 0.0
    if (mem[Mem.MEAN_RUN] * cfg[Cfg.TS] >= 2.0 * cfg[Cfg.CHANGE_TIME] and mem[Mem.RUN] == 0.0
            and abs(e) <= cfg[Cfg.CHANGE_Z] * sd
            and mem[Mem.T_CONTACT] >= max(cfg[Cfg.CHANGE_WARMUP], CHANGE_WINDOW)):
        reset_mean(mem)
        count_change(mem)
        request_change_rerun(mem, cfg, CHANGE_WINDOW / cfg[Cfg.TS])
        return True
    return False


@njit(cache=True)
def _run_test(e, sd, zm, cfg, mem):
    """The run test on one residual ``e`` [Nm] of spread ``sd``: a run of samples beyond
    ``change_threshold`` sd on one side for ``change_time`` s is a change, learnt afresh from
    the sample it most likely came at among the run's and three SVF delays before it. Within
    the bound the residual's variance is learnt slowly, gated: a change's own residual never
    enters (nor one whose average is half-way to a change)."""
    z = cfg[Cfg.CHANGE_Z]
    held = e * mem[Mem.RUN] > 0.0 and abs(e) > CHANGE_HOLD * z * sd
    if abs(e) <= z * sd and not held:
        mem[Mem.RUN] = 0.0
        if zm <= 0.5 * CHANGE_Z_MEAN:
            mem[Mem.RESID_VAR] += (e * e - mem[Mem.RESID_VAR]) * cfg[Cfg.TS] / NOISE_TIME
        return
    if e * mem[Mem.RUN] < 0.0:
        mem[Mem.RUN] = 0.0
    mem[Mem.RUN] += 1.0 if e > 0.0 else -1.0
    if abs(mem[Mem.RUN]) * cfg[Cfg.TS] < cfg[Cfg.CHANGE_TIME]:
        return
    count_change(mem)
    request_change_rerun(mem, cfg, abs(mem[Mem.RUN]))


@njit(cache=True)
def watch_change(x, P, ul, cfg, phys, mem):
    """One sample of the change tests in contact; ``ul``: the update-law inputs (the SVF's
    wall torque ``ul[5]`` [Nm], r ``ul[6]`` [rad], r_dot ``ul[1]`` [rad/s]). The residual's
    RMS is learnt (a plain mean over the first second) once ``change_warmup`` s in contact
    have passed since a (re)start, and kept over restarts (the rig's noise does not change
    with the wall)."""
    if cfg[Cfg.CHANGE_TIME] <= 0.0 or mem[Mem.CONTACT] == 0.0 or math.isnan(ul[5]):
        mem[Mem.RUN] = 0.0
        return
    n_learn = 1.0 / cfg[Cfg.TS]
    if mem[Mem.RESID_N] < n_learn and mem[Mem.T_CONTACT] < cfg[Cfg.CHANGE_WARMUP]:
        mem[Mem.RESID_N] = 0.0
        mem[Mem.RESID_VAR] = 0.0
        mem[Mem.RUN] = 0.0
        reset_mean(mem)
        return
    L = phys[P_LEVER]
    rs, rd = ul[6], ul[1]
    t_hat = L * wall_force_hat(x, rs, rd, L, cfg[Cfg.UNILATERAL] > 0.0)
    e = ul[5] - t_hat
    if mem[Mem.RESID_N] < n_learn:
        mem[Mem.RESID_N] += 1.0
        mem[Mem.RESID_VAR] += (e * e - mem[Mem.RESID_VAR]) / mem[Mem.RESID_N]
        return
    var_p, sd = _residual_spread(x, P, rs, rd, t_hat, cfg, mem, L)
    zm = _mean_residual_z(e, rd, var_p, t_hat, cfg, mem)
    _hold_implied_kw(x, P, zm, mem[Mem.RUN] == 0.0 and abs(e) <= cfg[Cfg.CHANGE_Z] * sd, cfg,
                     mem)
    if _averaged_change(e, sd, zm, cfg, mem):
        return
    _run_test(e, sd, zm, cfg, mem)


@njit(cache=True)
def reset_mean(mem):
    """The averaged test starts again."""
    mem[Mem.MEAN_W] = 0.0
    mem[Mem.MEAN_RESID] = 0.0
    mem[Mem.MEAN_VAR] = 0.0
    mem[Mem.MEAN_TORQUE] = 0.0
    mem[Mem.MEAN_RUN] = 0.0
    mem[Mem.WIDE_N] = 0.0
    mem[Mem.QUIET] = 0.0
    mem[Mem.QUIET_BEFORE] = 0.0


@njit(cache=True)
def _hold_implied_kw(x, P, zm, quiet, cfg, mem):
    """Kw's 95 % interval held wide enough to hold the Kw the averaged residual implies,
    ``Kw (1 + m / T)`` (``m`` the averaged residual, ``T`` the averaged wall torque), while
    that average stands beyond CHANGE_Z_WIDEN sd (``zm``) for twice ``change_time`` and no
    test has called a change (``quiet``): the interval says what the residual says before
    a test is sure (never wider than the prior). Not for an average within
    CHANGE_WIDEN_MIN of the wall torque (the model's own error), and only after the average
    was within CHANGE_Z_WIDEN for QUIET_BEFORE s in contact: a changed wall is a fit that
    was good and went bad; a model's own error is there from the start."""
    if mem[Mem.T_CONTACT] < max(cfg[Cfg.CHANGE_WARMUP], CHANGE_WINDOW):
        mem[Mem.WIDE_N] = 0.0
        mem[Mem.QUIET] = 0.0
        return
    if zm <= CHANGE_Z_WIDEN:
        mem[Mem.WIDE_N] = 0.0
        mem[Mem.QUIET] += cfg[Cfg.TS]
        return
    if mem[Mem.WIDE_N] == 0.0:
        mem[Mem.QUIET_BEFORE] = mem[Mem.QUIET]
        mem[Mem.QUIET] = 0.0
    mem[Mem.WIDE_N] += 1.0
    if not quiet or _widening(cfg, mem) == 0.0:
        return
    m, tbar = mem[Mem.MEAN_RESID] / mem[Mem.MEAN_W], mem[Mem.MEAN_TORQUE] / mem[Mem.MEAN_W]
    if abs(m) <= CHANGE_WIDEN_MIN * tbar:
        return
    sd = min(max(x[State.KW], 0.0) * abs(m) / max(tbar, 1e-300) / Z95, cfg[Cfg.KW0_STD])
    sf = sd / math.sqrt(max(P[State.KW, State.KW], 1e-300))
    if sf > 1.0:
        scale_state(P, State.KW, sf)


@njit(cache=True)
def _widening(cfg, mem):
    """1.0 while ``_hold_implied_kw`` may hold Kw's interval wide (the average's spread
    then keeps the estimate's share from before: the width so added is no knowledge)."""
    return 1.0 if (mem[Mem.WIDE_N] * cfg[Cfg.TS] >= 2.0 * cfg[Cfg.CHANGE_TIME]
                   and mem[Mem.QUIET_BEFORE] >= QUIET_BEFORE) else 0.0


@njit(cache=True)
def _mean_residual_z(e, rd, var_p, t_hat, cfg, mem):
    """The torque residual ``e`` [Nm] averaged over the last CHANGE_WINDOW s in contact
    (exponentially), in sd of that average (0 until the window holds one independent
    sample). Its variance: the learnt noise over the independent samples in the window, the
    estimate's own share ``var_p`` [Nm^2] (not averaged down), at least ``change_floor`` of
    the average wall torque. A sample is correlated with its neighbours over the SVF's delay
    or the time the lever (at ``rd`` [rad/s]) takes to cross an output encoder step,
    whichever is longer, and weighs the share of an independent sample it is; a clipped
    sample (``t_hat`` 0) weighs nothing."""
    a = cfg[Cfg.TS] / CHANGE_WINDOW
    crossed = steps_crossed(rd, cfg)
    tq = CHANGE_WINDOW
    if crossed * CHANGE_WINDOW > cfg[Cfg.SVF_DELAY]:
        tq = min(cfg[Cfg.SVF_DELAY] / min(crossed, 1.0), CHANGE_WINDOW)
    w = cfg[Cfg.TS] / tq if t_hat != 0.0 else 0.0
    mem[Mem.MEAN_W] += a * (w - mem[Mem.MEAN_W])
    mem[Mem.MEAN_RESID] += a * (w * e - mem[Mem.MEAN_RESID])
    mem[Mem.MEAN_TORQUE] += a * (w * abs(t_hat) - mem[Mem.MEAN_TORQUE])
    if _widening(cfg, mem) == 0.0:
        mem[Mem.MEAN_VAR] += a * (max(var_p, 0.0) - mem[Mem.MEAN_VAR])
    n = mem[Mem.MEAN_W] / a               # independent samples in the window
    if n < 1.0:
        return 0.0
    m = mem[Mem.MEAN_RESID] / mem[Mem.MEAN_W]
    sd = max(math.sqrt(mem[Mem.RESID_VAR] / n + mem[Mem.MEAN_VAR]),
             cfg[Cfg.CHANGE_FLOOR] * mem[Mem.MEAN_TORQUE] / mem[Mem.MEAN_W])
    return abs(m) / max(sd, 1e-300)


@njit(cache=True)
def request_change_rerun(mem, cfg, run):
    """Ask ``step.ekf_step`` to re-learn the wall from where it changed: ``run`` samples
    found it, and the SVF's delay lies before them (``rerun.rerun_changed``)."""
    mem[Mem.REWIND] = -(run + math.ceil(cfg[Cfg.SVF_DELAY] / cfg[Cfg.TS]))


@njit(cache=True)
def count_change(mem):
    """One wall change more (a new wall learnt), unless a fading episode counted this one
    already in the last second."""
    if mem[Mem.FADED] < 0.0:
        return
    mem[Mem.CHANGES] += 1.0
    mem[Mem.STARTS] += 1.0
