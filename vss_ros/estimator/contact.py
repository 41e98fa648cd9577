"""TODO."""
from __future__ import annotations

import math

from numba import njit

from vss_ros.estimator.hinge import DETECT_SAMPLES, hinge_fit
from vss_ros.estimator.layout import Cfg, Mem, State
from vss_ros.model import P_KB, P_LEVER

DETECT_WINDOW = 0.5     # [s] of (r, T_w) history the contact detector fits its hinge to




@njit(cache=True)
def learn_free_noise(mem, tw):
    """One more sample ``tw`` [Nm] into the wall torque's free-motion mean square (a plain
    mean over the samples so far), and if negative into that of the negative samples
    (``free_ms``)."""
    mem[Mem.FREE_N] += 1.0
    mem[Mem.FREE_MS] += (tw * tw - mem[Mem.FREE_MS]) / mem[Mem.FREE_N]
    if tw < 0.0:
        mem[Mem.NEG_N] += 1.0
        mem[Mem.NEG_MS] += (tw * tw - mem[Mem.NEG_MS]) / mem[Mem.NEG_N]


@njit(cache=True)
def _frozen_torque(x, ul, cfg, phys):
    """The SVF wall torque's error [Nm] a quantised output reading can hold for as long as
    the lever stays within a step: the spring's stiffness times half a step of the output
    encoder while the lever crosses less than one step in the SVF's delay, averaged down
    with the steps it crosses in it beyond. A lever at rest reads ``K e`` with ``e`` its
    (one, frozen) quantisation error, up to ``K q / 2`` (1.2 Nm at 10 bit, Kvsa 400): not
    noise to learn a threshold from, a bound to add to it."""
    ke = max(x[State.KVSA], 0.0)
    if cfg[Cfg.BELT] > 0.0:
        ke = ke * phys[P_KB] / (ke + phys[P_KB])
    return 0.5 * ke * cfg[Cfg.R_STEP] / max(steps_crossed(ul[1], cfg), 1.0)


@njit(cache=True)
def steps_crossed(rd, cfg):
    """Output encoder steps the lever crosses in the SVF's delay at ``rd`` [rad/s]: below
    one, a sample's quantisation error stays over more than the filter's memory."""
    q = cfg[Cfg.R_STEP]
    return abs(rd) * cfg[Cfg.SVF_DELAY] / q if q > 0.0 else 1.0


@njit(cache=True)
def _beyond_frozen(tw, frozen):
    """The wall torque ``tw`` [Nm] beyond what a frozen quantisation error explains
    (``_frozen_torque``), with its sign: what the free-motion noise is learnt from."""
    return math.copysign(max(abs(tw) - frozen, 0.0), tw)


@njit(cache=True)
def contact_level(cfg, ms, frozen):
    """The wall torque [Nm] above which a sample counts towards a contact:
    ``contact_threshold`` RMS of the free-motion noise beyond the frozen quantisation
    error (``ms`` its mean square), at least ``contact_torque_min``, on top of that
    error's bound ``frozen``."""
    return frozen + max(cfg[Cfg.CONTACT_K] * math.sqrt(ms), cfg[Cfg.CONTACT_MIN])


@njit(cache=True)
def free_ms(mem):
    """The free-motion wall torque's mean square [Nm^2] the contact thresholds are set by:
    the one over the samples below the threshold, or, where that is more than four times
    the one over the negative samples, the latter. A wall only pushes, so a negative wall
    torque is noise, and the free-motion noise is symmetric (over 20 s its negative half's
    RMS is within 10 % of the whole's at 10-14 bit, 200-1000 Hz, with and without the
    parasitic effects): an RMS twice its negative half's is a contact in the first window,
    whose torque rose slowly enough to stay below the threshold it raised (a 10-bit
    contact 0.33 s into a recording: RMS 0.48 Nm for 0.10, the threshold never crossed,
    no wall found in 60 s). The negative half alone, from a short window, errs both ways
    (high where a few frozen-cell errors at 10 bit are negative, and a weak contact is
    then never found; low where a 12-bit quantisation bump is positive, and found early),
    and a motion's first samples at 10 bit carry a positive spike that fools the ratio: so
    the contact detector consults it only once a whole window went by without a contact
    (over 240 random rigs and walls: detections before the contact 7 -> 0, Kw covered
    >= 90 % of the time on 224 -> 228; the 10-bit -1 mm offset's worst motion 4.7 -> 2.0 %)."""
    if mem[Mem.NEG_N] > 0.0 and mem[Mem.FREE_MS] > 4.0 * mem[Mem.NEG_MS]:
        return mem[Mem.NEG_MS]
    return mem[Mem.FREE_MS]


@njit(cache=True)
def watch_contact(x, P, ul, cfg, phys, mem, buf):
    """Contact detection from the data (SPEC 1.3: the wall is unknown).

    Until a contact is found the filter runs without a wall. The wall torque measured
    through the SVF, ``T_w``, is compared with its free-motion RMS; ``DETECT_SAMPLES`` in a
    row above ``contact_threshold`` times that RMS (and above ``contact_torque_min``) on
    top of the frozen quantisation error's bound (``_frozen_torque``; the RMS is learnt
    from what lies beyond it) make a contact. Its rest position is then fitted to the last
    ``DETECT_WINDOW`` s as a hinge and fused with the rig file's prior; Kw, Dw restart from
    their prior widths with the boost schedule (a new wall learns as fast as at a fresh
    start).

    A wall found is kept when the lever leaves it: the same object touched again goes on
    being learnt. Before, after ``relearn_after`` s out of contact the next contact was a new
    wall, so that a motion in and out of contact (the report's 0.5 Hz sine, the wall 1 mm off
    a 10 mm prior; ``benchmarks/reference.py``) learnt the wall afresh every cycle: 30 times
    in 60 s, Kw -2.2 % at 14 bit, -8.5 % at 10 bit at the end (now once: -0.04 %, -5.0 % +- 5 %
    at 10 bit, where the periodic motion tells the place little). A different wall there shows
    in the change detector (``watch_change``), one further away as a wall not seen
    (``watch_absence``), and after ``relearn_after`` s away the detector watches for one
    nearer: found where the kept one is not (its hinge fit more than 3 sd from the kept
    place), it is a new wall.
    """
    L = phys[P_LEVER]
    ts = cfg[Cfg.TS]
    nb = buf.shape[0]
    if cfg[Cfg.WALL_REST_STD] == 0.0:
        # the rig file's wall is exact, in the model from the start (also after the width
        # was set to 0 live) unless it went (watch_absence); a new wall there shows in the
        # change detector's residual
        if mem[Mem.ABSENT] >= 0.0:
            mem[Mem.FOUND] = 1.0
        tw, rs = ul[5], ul[6]
        if mem[Mem.FREE_N] < nb and not math.isnan(tw) and rs * L < x[State.WALL_REST]:
            learn_free_noise(mem, tw)      # for a gone wall's return
        return
    if mem[Mem.FOUND] > 0.0:
        if x[State.R] * L - x[State.WALL_REST] > 0.0:
            mem[Mem.T_OUT] = 0.0
            return
        mem[Mem.T_OUT] += ts
        if mem[Mem.T_OUT] <= cfg[Cfg.RELEARN_AFTER]:
            return
        if mem[Mem.T_OUT] - ts <= cfg[Cfg.RELEARN_AFTER]:
            # away from the wall: a known one is kept (the same object touched again; a
            # different one there shows in the change detector, one further away as a wall
            # not seen, watch_absence), and the detector watches for one nearer
            mem[Mem.ABOVE] = 0.0
            mem[Mem.HIST_FILL] = 0.0
    tw, rs = ul[5], ul[6]
    if math.isnan(tw) or math.isnan(rs):
        return
    head = int(mem[Mem.HIST_HEAD])
    buf[head, 0], buf[head, 1], buf[head, 2] = rs, tw, ul[1]
    mem[Mem.HIST_HEAD] = (head + 1) % nb
    mem[Mem.HIST_FILL] = min(mem[Mem.HIST_FILL] + 1.0, nb)
    # the negative half is consulted once a whole window went by without a contact
    ms = free_ms(mem) if mem[Mem.FREE_N] >= nb else mem[Mem.FREE_MS]
    frozen = _frozen_torque(x, ul, cfg, phys)
    thr = contact_level(cfg, ms, frozen)
    if tw > thr:
        mem[Mem.ABOVE] += 1.0
    else:
        # the noise level, from the first window of free motion only: a threshold that kept
        # learning would climb with a slowly rising contact torque and never be crossed
        mem[Mem.ABOVE] = 0.0
        if mem[Mem.FREE_N] < nb:
            learn_free_noise(mem, _beyond_frozen(tw, frozen))
    # a contact needs some free motion to judge the noise by, or a whole window in touch
    # (a recording that starts in contact)
    if not ((mem[Mem.ABOVE] >= DETECT_SAMPLES and mem[Mem.FREE_N] >= nb // 2)
            or mem[Mem.ABOVE] >= nb):
        return
    # the fit is judged by the torque beyond the frozen quantisation error
    xh, sh, hkw, hdw, kink = hinge_fit(buf, int(mem[Mem.HIST_FILL]), int(mem[Mem.HIST_HEAD]), L,
                                        cfg[Cfg.R_STEP], thr - frozen,
                                        max(cfg[Cfg.SVF_DELAY] / ts, 1.0))
    # the SVF rounds the hinge (the filtered torque of a hinge lies above the hinge of the
    # filtered angle), which moves the fitted wall nearer by up to the distance the lever
    # travels in the filter's delay: that is the fit's width at least
    sh = math.sqrt(sh * sh + (abs(ul[1]) * L * cfg[Cfg.SVF_DELAY]) ** 2)
    if mem[Mem.FOUND] > 0.0:
        mem[Mem.T_OUT] = 0.0
        mem[Mem.ABOVE] = 0.0
        if abs(xh - x[State.WALL_REST]) <= 3.0 * math.sqrt(sh * sh + P[State.WALL_REST, State.WALL_REST]):
            return              # the known wall, met a little before its estimated place
    # where the wall is goes to ekf_step in x and P, which re-runs the window from the
    # contact and starts Kw, Dw there (place_wall); this step's prediction is discarded
    mem[Mem.FOUND] = 1.0
    mem[Mem.T_OUT] = 0.0
    mem[Mem.T_CONTACT] = 0.0
    mem[Mem.STARTS] += 1.0
    mem[Mem.HINGE_KW], mem[Mem.HINGE_DW] = hkw, hdw
    mem[Mem.PLACE_FREE] = 0.0 if kink else 1.0
    for i in range(x.shape[0]):
        P[i, State.WALL_REST] = 0.0
        P[State.WALL_REST, i] = 0.0
    s0 = cfg[Cfg.WALL_REST_STD]
    m0 = cfg[Cfg.WALL_REST]
    w = s0 * s0 / (s0 * s0 + sh * sh)
    x[State.WALL_REST] = m0 + w * (xh - m0)
    P[State.WALL_REST, State.WALL_REST] = s0 * s0 * sh * sh / (s0 * s0 + sh * sh)
    mem[Mem.REWIND] = 1.0
