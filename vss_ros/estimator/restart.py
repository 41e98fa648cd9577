"""Learning a wall afresh: Kw, Dw back to their prior (at a change, a return, a contact),
the lever's rate widened where a new wall sets it ringing, a found wall placed."""
from __future__ import annotations

from numba import njit

from vss_ros.estimator.glr import glr_reset
from vss_ros.estimator.layout import Cfg, Mem, State

FRESH_RATE_STD = 0.5    # [rad/s] the lever's rate at a fresh start (and a wall's restart)


@njit(cache=True)
def restart_wall(x, P, cfg, mem):
    """Learn Kw and Dw afresh (a new or changed wall, or a gone one back: in the model from
    here) as at a fresh start: from kw0, dw0 at their prior widths, cross-covariances
    cleared, the boost schedule restarted (``Mem.RELEARNT``)."""
    mem[Mem.FOUND] = 1.0
    mem[Mem.RELEARNT] = 1.0
    mem[Mem.PASS] = -1.0
    x[State.KW] = cfg[Cfg.KW0]
    x[State.DW] = cfg[Cfg.DW0]
    for j in (State.KW, State.DW):
        for i in range(x.shape[0]):
            P[i, j] = 0.0
            P[j, i] = 0.0
    P[State.KW, State.KW] = cfg[Cfg.KW0_STD] ** 2
    P[State.DW, State.DW] = cfg[Cfg.DW0_STD] ** 2
    mem[Mem.T_CONTACT] = 0.0
    mem[Mem.ABSENT] = 0.0
    mem[Mem.SEEN] = 0.0
    mem[Mem.UNSEEN] = 0.0
    glr_reset(mem)
    mem[Mem.DEPTH_MAX] = 0.0


@njit(cache=True)
def restart_output(x, P, cfg):
    """The lever's angle and rate at their fresh-start widths (``initial_state``), their
    cross-covariances cleared, where a changed or returning wall is learnt afresh. The
    change point is the likeliest sample, not a known one, and the state there may hold
    the change's first samples taken with the old wall; and a new wall met at speed sets
    the lever ringing, which a filter sure of the rate the old wall gave does not follow
    (the new Dw then absorbs the ringing)."""
    for j in (State.R, State.R_DOT):
        for i in range(x.shape[0]):
            P[i, j] = 0.0
            P[j, i] = 0.0
    P[State.R, State.R] = cfg[Cfg.R_STEP] ** 2
    P[State.R_DOT, State.R_DOT] = FRESH_RATE_STD ** 2


@njit(cache=True)
def place_wall(x, P, mem, xw, pxw, kw, dw, cfg):
    """The wall as the detector found it, on a state from before the contact: learnt afresh
    at the prior widths, but linearised about ``kw``, ``dw`` (the hinge fit's Kw, Dw; the
    estimate's in ``relinearise``) instead of kw0, dw0: at Kw ~ 0 the wall position has no
    effect in the linearised model, and the first samples move xw0, Kw and Dw along the
    wrong lines. The means are the data's, the widths the prior's: next to nothing is
    counted twice."""
    restart_wall(x, P, cfg, mem)
    mem[Mem.RELEARNT] = 0.0           # the means are the fit's, not kw0, dw0
    for i in range(x.shape[0]):
        P[i, State.WALL_REST] = 0.0
        P[State.WALL_REST, i] = 0.0
    P[State.WALL_REST, State.WALL_REST] = pxw
    x[State.WALL_REST] = xw
    # within two prior widths: a fit on the few samples beyond a quantised kink can be as
    # steep as they like, a start the data never pull back
    x[State.KW] = min(kw, cfg[Cfg.KW0] + 2.0 * cfg[Cfg.KW0_STD])
    x[State.DW] = min(dw, cfg[Cfg.DW0] + 2.0 * cfg[Cfg.DW0_STD])
