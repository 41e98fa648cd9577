"""TODO."""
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
    """Fading memory for the wall (a strong tracking filter's fading factor, on the wall
    parameters only), on the predicted covariance: output innovations whose moving NIS
    exceeds ``fading_nis`` say the wall model is wrong now, so Kw and Dw forget in
    proportion (per step at most by FADE_MAX, and never wider than the prior: the filter
    stays numerically sound at a violent step, where the NIS reaches 1e4).

    A fading episode that widens Kw's variance by FADE_CHANGE (for a wall learnt for
    ``change_warmup`` s) is a change the residual test may not have called (the wall
    re-learnt on the way): it counts as one, once, until a quiet second (``Mem.FADED`` < 0
    counts that second down). An episode's widening is forgotten over ``FADE_GAP`` s of
    quiet steps, not at the first: the moving NIS of a changed wall dips below the bound
    now and then, and with the sum reset at each dip a 200 -> 1000 N/m step on the sine,
    re-learnt by fading, went uncounted (2 of 287 change times from 12.5 to 30 s; live:
    ``wall_changes`` 0 in two CI runs of the wall-change test).

    A change so counted is learnt afresh from its likeliest sample (``rerun_changed``,
    from the episode's start ``Mem.FADE_N`` samples back), as one the residual test found: only
    counted, the fading's own excursions stayed in the estimate. With Kw and Dw widened to
    their priors and Kw held at 0 by its projection, an 11-bit stiffer wall took Dw to
    475 +- 47 N s/m for 2 in 0.2 s (Dw covered 17.9 % of the time after it, still 14 at 60 s;
    now 100 %); a 10-bit lost contact's lever ringing took Dw to 46 +- 20 and the wall back
    1 s later was not seen (Kw covered 84.7 %; now 100 %). False changes in 64 minutes of
    unchanging walls: 6 before, 6 after (``benchmarks/tracking.py --false-changes``).

    A wall re-learnt from kw0, dw0 at a change or a return (``Mem.RELEARNT``) is not faded in
    its first ``FADE_GATE`` s in contact: its Kw and Dw are at their prior widths already,
    and the large innovations then are the linearisation about a Kw still +-3000 N/m wide
    in a lever the change set ringing (some 27 Hz after a stiffer wall, 7 samples a period
    at 200 Hz), not a wall that changed again; faded, Kw and Dw stayed at their prior widths
    and each sample moved them by as much: a 12-bit 200 -> 1000 N/m step took Dw to 250-720
    +- 47 N s/m for 2 within 0.5 s on 4 of 9 motions (Kw between 0 and 3800 N/m from sample
    to sample), back by 5 s (Dw covered 87.9 % of the time on the worst; now 100 %, Kw
    within 2 % in 0.04 s median, 0.06 s worst, for 0.61 and 2.35 s). A wall the contact
    detector placed (``place_wall``: from the hinge fit's Kw, Dw) is faded from the first
    sample as before: not fading any wall for 0.25 s took two more of 120 random rigs below
    90 % coverage and a third from 54 to 29 % (``benchmarks/unseen.py``), and the 14-bit
    place 0.3 s after the contact +0.11 -> +0.52 mm (``benchmarks/first_contact.py``).
    0.25 and 0.5 s measured alike but for a 12-bit
    lost contact (0.92 and 0.55 s median to 2 %, 1.28 before); 2 s (the change test's
    warm-up) left an 11-bit returning wall at -10 % (Kw covered 0 %).
    """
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
