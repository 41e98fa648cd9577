"""Fading memory for the wall: Kw, Dw forget while the output innovations say the wall model
is wrong (the fading factor of a strong tracking filter, Zhou and Frank 1996, on the wall
parameters only; docs/estimator.md, change handling)."""
from __future__ import annotations

import math

from numba import njit

from vss_ros.estimator.change import count_change, request_change_rerun
from vss_ros.estimator.kalman import scale_state
from vss_ros.estimator.layout import Cfg, Mem, State

FADE_CHANGE = math.log(100.0)  # a fading episode widening Kw's variance this much: a change
FADE_MAX = 4.0          # largest fading factor (variance multiplier) of one step
FADE_GATE = 0.5         # [s] in contact a wall re-learnt at a change is not faded for (fade)
FADE_GAP = 0.25         # [s] time constant a fading episode's widening is forgotten with


@njit(cache=True)
def _fade_wall(P, lam, cfg):
    """Widen Kw and Dw by the fading factor ``lam`` (variance; at most FADE_MAX a step,
    never wider than the prior): P <- D P D with D = sqrt(lam) on the wall rows. Returns
    the factor Kw's variance got."""
    lam = min(lam, FADE_MAX)
    kw_factor = 1.0
    for j, w0 in ((State.KW, cfg[Cfg.KW0_STD]), (State.DW, cfg[Cfg.DW0_STD])):
        sf = min(math.sqrt(lam), w0 / math.sqrt(max(P[j, j], 1e-300)))
        if sf > 1.0:
            scale_state(P, j, sf)
            if j == State.KW:
                kw_factor = sf * sf
    return kw_factor


@njit(cache=True)
def fade(P, cfg, mem, contact):
    """Fading memory for the wall on the predicted covariance: while the output
    innovations' moving NIS exceeds ``fading_nis`` Kw and Dw forget in proportion (per step
    at most by FADE_MAX, never wider than the prior).

    A fading episode that widens Kw's variance by FADE_CHANGE (a wall learnt for
    ``change_warmup`` s) is a change the residual test may not have called: it counts as
    one, once, until a quiet second (``Mem.FADED`` < 0 counts that second down), and is
    learnt afresh from its likeliest sample (``rerun.rerun_changed``) from the episode's
    start. An episode's widening is forgotten over FADE_GAP s of quiet steps, not at the
    first (a changed wall's NIS dips below the bound now and then). A wall re-learnt from
    kw0, dw0 (``Mem.RELEARNT``) is not faded in its first FADE_GATE s in contact: its
    innovations then are the linearisation about a Kw still at its prior width in a lever
    the change set ringing, not a wall that changed again."""
    learning = mem[Mem.RELEARNT] > 0.0 and mem[Mem.T_CONTACT] <= FADE_GATE
    if (contact > 0.0 and not learning and cfg[Cfg.FADE_TIME] > 0.0
            and mem[Mem.FADE_NIS] > cfg[Cfg.FADE_NIS]):
        lnf = math.log(_fade_wall(P, mem[Mem.FADE_NIS] / cfg[Cfg.FADE_NIS], cfg))
        if mem[Mem.FADED] < 0.0:
            mem[Mem.FADED] = -1.0
        else:
            if mem[Mem.FADED] == 0.0:
                mem[Mem.FADE_N] = 0.0
            mem[Mem.FADED] += lnf
            mem[Mem.FADE_N] += 1.0
            if mem[Mem.FADED] > FADE_CHANGE and mem[Mem.T_CONTACT] > cfg[Cfg.CHANGE_WARMUP]:
                count_change(mem)
                mem[Mem.FADED] = -1.0
                if mem[Mem.REWIND] == 0.0:
                    request_change_rerun(mem, cfg, mem[Mem.FADE_N])
    elif mem[Mem.FADED] > 0.0:
        mem[Mem.FADE_N] += 1.0
        mem[Mem.FADED] *= math.exp(-cfg[Cfg.TS] / FADE_GAP)
        if mem[Mem.FADED] < 0.01:     # a widening by 1 %: the episode is over
            mem[Mem.FADED] = 0.0
    else:
        mem[Mem.FADED] = min(mem[Mem.FADED] + cfg[Cfg.TS], 0.0)
