"""TODO."""
from __future__ import annotations

import math

from numba import njit

from vss_ros.estimator.contact import steps_crossed
from vss_ros.estimator.dynamics import wall_force_hat
from vss_ros.estimator.kalman import scale_state
from vss_ros.estimator.layout import Cfg, Mem, State, Z95
from vss_ros.model import P_LEVER

CHANGE_HOLD = 0.75      # a change test's run goes on while beyond this share of its bound


CHANGE_WINDOW = 1.0     # [s] in contact the change test's residual is also averaged over


CHANGE_Z_MEAN = 4.0     # ... a change when that average is beyond this many of its sd


CHANGE_Z_WIDEN = 2.0    # ... Kw's interval held to the Kw it implies beyond this many


CHANGE_WIDEN_MIN = 0.05  # ... and beyond this share of the wall torque


QUIET_BEFORE = 2.0      # ... after it was within CHANGE_Z_WIDEN for this long [s] in contact


@njit(cache=True)
def watch_change(x, P, ul, cfg, phys, mem):
    """Wall change detection while in contact (the wall is not constant: SPEC 1.3).

    The residual ``e = T_w - L F_hat`` compares the wall torque measured through the SVF
    with the torque the current estimate gives for the same SVF-filtered r, r_dot (so both
    carry the filter's delay). Its RMS is learnt in contact once the estimate has settled
    (``change_warmup`` s after a start); a residual beyond ``change_threshold`` RMS on one
    side for ``change_time`` s is a changed wall, learnt afresh from the sample it most
    likely changed at (``rerun_changed``). A converged filter's residual changes sign with
    the noise; a wrong wall's residual does not. A run, once begun, goes on while the
    residual stays on its side beyond ``CHANGE_HOLD`` of the bound: a softer wall held
    deep and still at 10 bit gives a residual of about the bound itself (4 RMS of the SVF
    torque's noise there), which dipped inside it every few samples; undetected, Kw drifted
    from 1000 to 794 +- 22 N/m in 4 s for a true 200 (2 of 40 random motions). With the
    hold: 4 -> 1 of 80 softer-wall steps uncounted (that one re-learnt by fading), false
    changes 4 -> 6 in 64 minutes of unchanging walls; at 0.5: 0 of 80, but 10. A change
    too small for the run test on every sample (a softer wall met a few mm deep at 10 bit)
    shows in the residual averaged over ``CHANGE_WINDOW`` s (``_mean_residual_z``); until
    that average is sure, Kw's interval is held to the Kw it implies (``_hold_implied_kw``).
    """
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
    if mem[Mem.RESID_N] < n_learn:                 # the first second: plain mean
        mem[Mem.RESID_N] += 1.0
        mem[Mem.RESID_VAR] += (e * e - mem[Mem.RESID_VAR]) / mem[Mem.RESID_N]
        return
    # the residual's spread: the noise learnt (kept over restarts: the rig's noise does
    # not change with the wall) and the estimate's own uncertainty, g P g' with g the
    # torque's slopes in Kw, Dw, xw0 (wide right after a restart: no warm-up needed there).
    # Not while a fading episode widens Kw, Dw on a settled wall (nor while its widening is
    # being forgotten, FADE_GAP): that width is the change's symptom, not knowledge, and
    # with it in the spread the residual fell inside the bound and the run was lost (the
    # wall then re-learnt by fading alone, slower)
    g1, g2, g3 = L * (rs * L - x[State.WALL_REST]), L * L * rd, -L * max(x[State.KW], 0.0)
    if t_hat == 0.0 or (mem[Mem.FADED] > 0.0 and mem[Mem.T_CONTACT] > cfg[Cfg.CHANGE_WARMUP]):
        g1, g2, g3 = 0.0, 0.0, 0.0
    var_p = (g1 * g1 * P[State.KW, State.KW] + g2 * g2 * P[State.DW, State.DW] + g3 * g3 * P[State.WALL_REST, State.WALL_REST]
             + 2.0 * (g1 * g2 * P[State.KW, State.DW] + g1 * g3 * P[State.KW, State.WALL_REST] + g2 * g3 * P[State.DW, State.WALL_REST]))
    sd = max(math.sqrt(mem[Mem.RESID_VAR] + max(var_p, 0.0)), cfg[Cfg.CHANGE_FLOOR] * abs(t_hat))
    # the average is for changes the run test cannot see: it calls one only where the run
    # test has not (beyond its bound for twice change_time: a change the run test sees is
    # learnt from the run's change point), not while a run is on nor from a sample beyond
    # the run test's bound, not within change_warmup of a (re)start (a Dw 500 wall re-learnt
    # called a change 3-16 sd out every 0.1-0.3 s while it settled) and not from samples
    # where the clip is on (the SVF's rounding of the clipped force is no change)
    zm = _mean_residual_z(e, rd, var_p, t_hat, cfg, mem)
    _hold_implied_kw(x, P, zm, mem[Mem.RUN] == 0.0 and abs(e) <= cfg[Cfg.CHANGE_Z] * sd, cfg, mem)
    mem[Mem.MEAN_RUN] = mem[Mem.MEAN_RUN] + 1.0 if zm > CHANGE_Z_MEAN else 0.0
    if (mem[Mem.MEAN_RUN] * cfg[Cfg.TS] >= 2.0 * cfg[Cfg.CHANGE_TIME] and mem[Mem.RUN] == 0.0
            and abs(e) <= cfg[Cfg.CHANGE_Z] * sd
            and mem[Mem.T_CONTACT] >= max(cfg[Cfg.CHANGE_WARMUP], CHANGE_WINDOW)):
        # the change lies somewhere in the window, mostly before the record: the wall is
        # learnt afresh from the record's oldest sample
        reset_mean(mem)
        count_change(mem)
        request_change_rerun(mem, cfg, CHANGE_WINDOW / cfg[Cfg.TS])
        return
    z = cfg[Cfg.CHANGE_Z]
    held = e * mem[Mem.RUN] > 0.0 and abs(e) > CHANGE_HOLD * z * sd
    if abs(e) <= z * sd and not held:
        mem[Mem.RUN] = 0.0
        # slow, gated update: a change's own residual never enters (nor one whose average
        # over the window is half-way to a change)
        if zm <= 0.5 * CHANGE_Z_MEAN:
            mem[Mem.RESID_VAR] += (e * e - mem[Mem.RESID_VAR]) * cfg[Cfg.TS] / 5.0
        return
    if e * mem[Mem.RUN] < 0.0:
        mem[Mem.RUN] = 0.0
    mem[Mem.RUN] += 1.0 if e > 0.0 else -1.0
    if abs(mem[Mem.RUN]) * cfg[Cfg.TS] < cfg[Cfg.CHANGE_TIME]:
        return
    # The wall is learnt afresh from the sample the change most likely came at, among those
    # from the run's start back three SVF delays (by which the torque residual lags the
    # wall): ekf_step restores the recorded state there (r, r_dot not yet bent by the
    # misfit) and re-runs the samples since with Kw, Dw from kw0, dw0 at their prior widths
    # and the boost schedule restarted (rerun_changed). Measured over nine random motions
    # (benchmarks/tracking.py) against the last versions: a stiffer wall restarted in place
    # with the means kept: 200 -> 1000 N/m at 10 bit 1.43 -> 0.19 s median to 2 %, Dw 19.7
    # -> 2.7 at the end (its interval held 2 on no sample before); on the 0.5 Hz sine over 40
    # phases the same worst (3.2 % at 2.5-3.5 s), median 0.96 -> 0.60 %. A softer wall
    # re-run from one SVF delay before the run: see rerun_changed. Tried and dropped:
    # restarting in place from kw0 (a 14-bit step settled at Kw 80, Dw 220 with tight
    # intervals: the misfit had bent r_dot), a least-squares fit of the run's residuals
    # (over 0.1 s of SVF-delayed signals a stiffness step leaks into the damping term),
    # resetting only the parameter the fit named (a damping step was named a stiffness
    # step), the re-run started from a Bayesian least-squares fit of the wall torque since
    # the change (the output rings after a step: Dw 130 +- 0.7 for a true 2), keeping Dw's
    # mean at the re-run (a lost contact at 10 bit ended at Kw -44 % twice in six motions),
    # a two-sided CUSUM of the residual (normalised by its learnt long-run spread) instead of
    # the run test: sensitive to the 2-RMS shift of a soft wall at 10 bit, but 94 false
    # restarts in 32 minutes of unchanging walls (h 20), 8 at h 40, against 2 for the run
    # test; and a likelihood check every 0.25 s of a wall learnt afresh over the record
    # (restarts every 0.5-1 s on unchanging 10-bit walls at 10 nats, 1-4 a minute at 60: the
    # quantised innovations do not make a calibrated likelihood)
    count_change(mem)
    request_change_rerun(mem, cfg, abs(mem[Mem.RUN]))


@njit(cache=True)
def reset_mean(mem):
    """The change test's averages (``_mean_residual_z``) start again."""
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
    """While the averaged residual stands beyond CHANGE_Z_WIDEN sd (``zm``) for twice
    ``change_time`` and the change tests have not called a change (``quiet``: no run of the
    run test on, this sample within its bound), Kw's 95 % interval is held wide enough to
    hold the Kw that average implies, ``Kw (1 + m / T)`` with ``m`` the averaged residual and
    ``T`` the averaged wall torque: the interval says what the residual says before a test
    is sure (never wider than the prior). Not for an average within CHANGE_WIDEN_MIN of the
    wall torque: that is the model's own error (a settled Dw 500 wall at 14 bit leaves 1.2-2
    % with the average 2-3.7 sd out; widened from there, Kw wandered from -0.04 to -0.46 %
    at 60 s on 2 of 9 motions). Only after the average was within CHANGE_Z_WIDEN for
    QUIET_BEFORE s in contact: a changed wall is a fit that was good and went bad, a
    model's own error is there from the start (on the bundled recordings it leaves an
    average of 25-40 % of the wall torque at 3-4 sd for seconds on end, and without this
    condition the extended estimator of ``vss analyze`` went from 999 / 999 / 1001 to 1005
    / 998 / 989 N/m; with it, as before). The average's own spread keeps the estimate's
    share it had before (``_mean_residual_z``, ``Mem.WIDE_N``): the width so added is the
    symptom, not knowledge."""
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
    """1.0 while the averaged residual has stood beyond CHANGE_Z_WIDEN of its sd for twice
    ``change_time`` (``_hold_implied_kw`` may hold Kw's interval wide; the average's spread
    keeps the estimate's share from before)."""
    return 1.0 if (mem[Mem.WIDE_N] * cfg[Cfg.TS] >= 2.0 * cfg[Cfg.CHANGE_TIME]
                   and mem[Mem.QUIET_BEFORE] >= QUIET_BEFORE) else 0.0


@njit(cache=True)
def _mean_residual_z(e, rd, var_p, t_hat, cfg, mem):
    """The change test's second half: the torque residual ``e`` [Nm] averaged over the last
    ``CHANGE_WINDOW`` s in contact (exponentially), in standard deviations of that average
    (0 until the window holds one independent sample). Its variance: the learnt noise
    (``Mem.RESID_VAR``) over the independent samples in the window, and the estimate's own
    uncertainty ``var_p`` [Nm^2] (the same for every sample, not averaged down), and at
    least ``change_floor`` of the average wall torque ``t_hat`` [Nm] (the model's own error,
    as in the run test: a settled Dw 500 wall at 14 bit left an average of 0.035 Nm, 3-4
    sd); a sample where the wall torque is 0 (clipped) weighs nothing. The
    reading's quantisation error stays while the lever is within a step: a sample is taken
    as correlated with its neighbours over the SVF's delay or the time the lever (at ``rd``
    [rad/s]) takes to cross a step of the output encoder, whichever is longer, and weighted
    by the share of an independent sample it is (a lever at rest, which reads one error for
    as long as it rests, next to nothing). A softer wall met a few mm deep at 10 bit leaves
    a residual of 1-2 RMS of the noise on every sample, which the run test (4 RMS for
    ``change_time``) never sees; averaged over a second it stands 4-6 sd out (a 1000 ->
    200 N/m step on a slow multi-sine, ``benchmarks/reference.py``; before the step within
    0.6 sd), once the residual's noise is not learnt from it: beyond half of
    ``CHANGE_Z_MEAN`` the noise is not updated (with it, its RMS rose from 0.38 to 0.55 Nm
    after the step and the average stayed within 3.7 sd)."""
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
    sd = max(math.sqrt(mem[Mem.RESID_VAR] / n + mem[Mem.MEAN_VAR]), cfg[Cfg.CHANGE_FLOOR] * mem[Mem.MEAN_TORQUE] / mem[Mem.MEAN_W])
    return abs(m) / max(sd, 1e-300)


@njit(cache=True)
def request_change_rerun(mem, cfg, run):
    """Ask ekf_step to re-learn the wall from where it changed: ``run`` samples found it,
    and the SVF's delay lies before them (``rerun_changed``)."""
    mem[Mem.REWIND] = -(run + math.ceil(cfg[Cfg.SVF_DELAY] / cfg[Cfg.TS]))


@njit(cache=True)
def count_change(mem):
    """One wall change more (a new wall learnt), unless a fading episode counted this one
    already in the last second."""
    if mem[Mem.FADED] < 0.0:
        return
    mem[Mem.CHANGES] += 1.0
    mem[Mem.STARTS] += 1.0
