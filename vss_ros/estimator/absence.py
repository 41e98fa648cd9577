"""A wall gone while in contact (the object taken away), and a gone wall's return at the rig
file's exact place (docs/estimator.md, absence)."""
from __future__ import annotations

import math

from numba import njit

from vss_ros.estimator.change import request_change_rerun
from vss_ros.estimator.contact import (
    contact_level,
    DETECT_WINDOW,
    free_ms,
    learn_free_noise,
)
from vss_ros.estimator.hinge import DETECT_SAMPLES
from vss_ros.estimator.layout import Cfg, Mem, State
from vss_ros.estimator.restart import restart_wall
from vss_ros.model import P_LEVER


@njit(cache=True)
def watch_absence(x, P, ul, cfg, phys, mem):
    """A wall gone while in contact is a new wall when one comes back. In contact, the
    wall is *not seen* while the largest wall torque its 95 % interval allows,
    ``L (delta (Kw + 2 sd) + L |r_dot| (Dw + 2 sd))``, stays below the torque residual's
    noise RMS that the change detector learnt (and neither Kw nor Dw is 3 sd above 0), with
    ``delta`` the deepest the lever went into this wall since it was learnt afresh (a weak
    wall met shallow is below the noise there whatever it is). ``relearn_after`` s of that
    and the wall is *gone*: out of the model (Kw, Dw wait at their prior) until one is found
    again, by the contact detector when the place is unknown, else by ``watch_return``.
    A wall not seen is marked (``Mem.UNSEEN``): the change bank tests a jump against it
    from then on (``glr.glr_watch``), a wall met before it is gone being a jump from none."""
    if mem[Mem.ABSENT] < 0.0:
        if cfg[Cfg.WALL_REST_STD] == 0.0:
            _watch_return(ul, cfg, phys, mem, x[State.WALL_REST])
        return
    if mem[Mem.CONTACT] == 0.0 or mem[Mem.RESID_N] < 1.0 / cfg[Cfg.TS]:
        return
    sk = math.sqrt(max(P[State.KW, State.KW], 0.0))
    sd = math.sqrt(max(P[State.DW, State.DW], 0.0))
    L = phys[P_LEVER]
    delta = x[State.R] * L - x[State.WALL_REST]
    mem[Mem.DEPTH_MAX] = max(mem[Mem.DEPTH_MAX], abs(delta))
    bound = L * (mem[Mem.DEPTH_MAX] * (max(x[State.KW], 0.0) + 2.0 * sk)
                 + L * abs(x[State.R_DOT]) * (max(x[State.DW], 0.0) + 2.0 * sd))
    if x[State.KW] > 3.0 * sk or x[State.DW] > 3.0 * sd or bound >= math.sqrt(mem[Mem.RESID_VAR]):
        mem[Mem.ABSENT] = 0.0
        return
    mem[Mem.ABSENT] += cfg[Cfg.TS]
    mem[Mem.UNSEEN] = 1.0
    if mem[Mem.ABSENT] > cfg[Cfg.RELEARN_AFTER]:
        restart_wall(x, P, cfg, mem)       # at the prior, out of the model till seen
        mem[Mem.ABSENT] = -1.0
        mem[Mem.FOUND] = 0.0


@njit(cache=True)
def _watch_return(ul, cfg, phys, mem, xw):
    """A gone wall at the rig file's (exact) place is back when the wall torque measured
    through the SVF exceeds ``contact_threshold`` times its RMS while the wall was not seen
    (and ``contact_torque_min``) with r beyond the wall, ``DETECT_SAMPLES`` in a row: it is
    then learnt afresh from the sample it most likely came at (``rerun_changed``). Unlike
    the contact detector's (``watch_contact``) the level has no frozen quantisation term:
    the lever is beyond the wall's known place (with it a weak wall's return is found
    late)."""
    tw, rs = ul[5], ul[6]
    if math.isnan(tw):
        return
    if mem[Mem.FREE_N] < 0.5 * DETECT_WINDOW / cfg[Cfg.TS]:
        learn_free_noise(mem, tw)  # no free motion seen before: its noise learnt here first
        return
    level = contact_level(cfg, free_ms(mem), 0.0)
    if rs * phys[P_LEVER] <= xw or tw <= level:
        mem[Mem.SEEN] = 0.0
        if abs(tw) <= level:                # slow, gated: a returning wall never enters
            mem[Mem.FREE_MS] += (tw * tw - mem[Mem.FREE_MS]) * cfg[Cfg.TS] / 5.0
            if tw < 0.0:
                mem[Mem.NEG_MS] += (tw * tw - mem[Mem.NEG_MS]) * cfg[Cfg.TS] / 2.5
        return
    mem[Mem.SEEN] += 1.0
    if mem[Mem.SEEN] >= DETECT_SAMPLES:
        mem[Mem.STARTS] += 1.0
        request_change_rerun(mem, cfg, mem[Mem.SEEN])
