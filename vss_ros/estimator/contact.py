"""Contact detection from the data: where the wall is, found where the wall torque measured
through the SVF rises out of its free-motion noise (docs/estimator.md, contact)."""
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
    the one over the negative samples, the latter. A wall only pulls, so a negative wall
    torque is noise, and the free-motion noise is symmetric: an RMS twice its negative
    half's is a contact in the first window that rose too slowly to cross the threshold it
    raised. Consulted once a whole window went by without a contact."""
    if mem[Mem.NEG_N] > 0.0 and mem[Mem.FREE_MS] > 4.0 * mem[Mem.NEG_MS]:
        return mem[Mem.NEG_MS]
    return mem[Mem.FREE_MS]


@njit(cache=True)
def _given_wall(x, ul, cfg, mem, nb, L):
    """The rig file's wall is exact: in the model from the start (also after the width was
    set to 0 live) unless it went (``absence.watch_absence``); the free-motion noise is
    learnt for a gone wall's return."""
    if mem[Mem.ABSENT] >= 0.0:
        mem[Mem.FOUND] = 1.0
    tw, rs = ul[5], ul[6]
    if mem[Mem.FREE_N] < nb and not math.isnan(tw) and rs * L < x[State.WALL_REST]:
        learn_free_noise(mem, tw)


@njit(cache=True)
def _at_known_wall(x, cfg, mem, L):
    """True while a found wall is in touch or was left less than ``relearn_after`` s ago:
    the detector then rests. Once away that long it watches for a wall nearer than the
    known one (its window starts again)."""
    ts = cfg[Cfg.TS]
    if x[State.R] * L - x[State.WALL_REST] > 0.0:
        mem[Mem.T_OUT] = 0.0
        return True
    mem[Mem.T_OUT] += ts
    if mem[Mem.T_OUT] <= cfg[Cfg.RELEARN_AFTER]:
        return True
    if mem[Mem.T_OUT] - ts <= cfg[Cfg.RELEARN_AFTER]:
        mem[Mem.ABOVE] = 0.0
        mem[Mem.HIST_FILL] = 0.0
    return False


@njit(cache=True)
def _place_found(x, P, cfg, mem, xh, sh, hkw, hdw, kink):
    """A wall found at ``xh`` +- ``sh`` [m] (the hinge fit, with its Kw, Dw ``hkw``,
    ``hdw``): its place fused with the rig file's prior into x and P, and a re-run of the
    window from the contact asked of ``step.ekf_step`` (``restart.place_wall``)."""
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


@njit(cache=True)
def watch_contact(x, P, ul, cfg, phys, mem, buf):
    """Contact detection from the data (the wall's place is unknown): one sample of the SVF's
    wall torque ``ul[5]`` [Nm] at r ``ul[6]`` [rad] into the window ``buf``.

    ``DETECT_SAMPLES`` in a row above ``contact_threshold`` free-motion RMS (and
    ``contact_torque_min``) on top of the frozen quantisation error's bound make a contact;
    a contact needs half a window of free motion to judge the noise by, or a whole window in
    touch (a recording that starts in contact). The noise is learnt from the first window of
    free motion only (a threshold that kept learning would climb with a slowly rising
    contact). The place is the hinge fit's, widened by the distance the lever travels in the
    SVF's delay (the SVF rounds the hinge). A found wall is kept when the lever leaves it; a
    nearer one found more than 3 sd from it is a new wall. A wall gone in contact
    (``absence.watch_absence``) found within 3 sd of its place with the lever beyond it is its
    return: learnt afresh from its likeliest first sample, its place kept
    (``rerun.rerun_changed``; placed by the fit, whose window then holds the free samples at
    the same depths, it started poorly).
    """
    L = phys[P_LEVER]
    ts = cfg[Cfg.TS]
    nb = buf.shape[0]
    if cfg[Cfg.WALL_REST_STD] == 0.0:
        _given_wall(x, ul, cfg, mem, nb, L)
        return
    if mem[Mem.FOUND] > 0.0 and _at_known_wall(x, cfg, mem, L):
        return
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
        mem[Mem.ABOVE] = 0.0
        if mem[Mem.FREE_N] < nb:
            learn_free_noise(mem, _beyond_frozen(tw, frozen))
    if not ((mem[Mem.ABOVE] >= DETECT_SAMPLES and mem[Mem.FREE_N] >= nb // 2)
            or mem[Mem.ABOVE] >= nb):
        return
    # the fit is judged by the torque beyond the frozen quantisation error
    xh, sh, hkw, hdw, kink = hinge_fit(buf, int(mem[Mem.HIST_FILL]), int(mem[Mem.HIST_HEAD]),
                                       L, cfg[Cfg.R_STEP], thr - frozen,
                                       max(cfg[Cfg.SVF_DELAY] / ts, 1.0))
    sh = math.sqrt(sh * sh + (abs(ul[1]) * L * cfg[Cfg.SVF_DELAY]) ** 2)
    xw, pxw = x[State.WALL_REST], P[State.WALL_REST, State.WALL_REST]
    if (mem[Mem.ABSENT] < 0.0 and rs * L > xw
            and abs(xh - xw) <= 3.0 * math.sqrt(sh * sh + pxw)):
        # the gone wall back where it was, met with the lever beyond it: learnt afresh from
        # where it most likely came, its place kept (as at an exact place)
        mem[Mem.ABOVE] = 0.0
        mem[Mem.HIST_FILL] = 0.0
        mem[Mem.STARTS] += 1.0
        mem[Mem.REWIND] = -(DETECT_SAMPLES + math.ceil(cfg[Cfg.SVF_DELAY] / ts))
        return
    if mem[Mem.FOUND] > 0.0:
        mem[Mem.T_OUT] = 0.0
        mem[Mem.ABOVE] = 0.0
        if abs(xh - x[State.WALL_REST]) <= 3.0 * math.sqrt(
                sh * sh + P[State.WALL_REST, State.WALL_REST]):
            return              # the known wall, met a little before its estimated place
    _place_found(x, P, cfg, mem, xh, sh, hkw, hdw, kink)
