"""Readings that repeat earlier periods bit for bit (a motion periodic in whole samples on
a rig quieter than an encoder step: a simulation) hold the same errors again: the wall's
interval given out counts the copies once (docs/estimator.md, repeats)."""
from __future__ import annotations

import math

from numba import njit

from vss_ros.estimator.kalman import scale_state
from vss_ros.estimator.layout import Cfg, Mem, R_REP, R_Z, WALL_STATES

REPEAT_WINDOW = 16      # samples in a row whose readings must repeat for a period to be found


@njit(cache=True)
def _same_readings(rec, a, b):
    """Whether ring slots ``a`` and ``b`` recorded the same r, q1, q2 bit for bit (a missing
    reading is never the same)."""
    for i in range(3):
        if not rec[a, R_Z + i] == rec[b, R_Z + i]:
            return False
    return True


@njit(cache=True)
def repeats(rec, h, cfg, mem):
    """The earlier periods the readings of ring slot ``h`` (this sample) repeat bit for
    bit. The period is searched for every REPEAT_SEARCH s (the last REPEAT_WINDOW samples,
    the lever moving, found again that many samples back), then followed sample by sample
    (a sample repeating one a period back repeats as many periods as that one, plus one)
    until a reading differs."""
    nr = rec.shape[0]
    fill = int(mem[Mem.REC_FILL])
    p = int(mem[Mem.PERIOD])
    if p > 0:
        k = (h - p) % nr
        if p < fill and _same_readings(rec, h, k):
            return rec[k, R_REP] + 1.0
        mem[Mem.PERIOD] = 0.0
        mem[Mem.PERIOD_SEARCH] = 0.0
        return 0.0
    mem[Mem.PERIOD_SEARCH] += 1.0
    if mem[Mem.PERIOD_SEARCH] < cfg[Cfg.REPEAT_EVERY]:
        return 0.0
    mem[Mem.PERIOD_SEARCH] = 0.0
    w = REPEAT_WINDOW
    moving = False      # a lever at rest repeats its reading: ``n_corr``'s share
    for b in range(1, min(w, fill)):
        if rec[(h - b) % nr, R_Z] != rec[h, R_Z]:
            moving = True
            break
    if not moving:
        return 0.0
    for p in range(w, fill - w + 1):
        b = 0
        while b < w and _same_readings(rec, (h - b) % nr, (h - b - p) % nr):
            b += 1
        if b == w:
            mem[Mem.PERIOD] = p
            return rec[(h - p) % nr, R_REP] + 1.0
    return 0.0


@njit(cache=True)
def repeated_wall(P, m):
    """The covariance given out for a sample whose readings repeat ``m`` earlier periods bit
    for bit (``repeats``): N = m + 1 copies of one period's likelihood have its maximum (the
    estimate, which the filter's passes over the copies iterate towards) and N times its
    information (the filter's P, which stays the filter's own): the wall states' variances
    N times the filter's, their covariances with the other states sqrt(N) times."""
    g = math.sqrt(m + 1.0)
    for i in WALL_STATES:
        scale_state(P, i, g)


@njit(cache=True)
def last_repeats(mem, rec):
    """The earlier periods the last recorded sample's readings repeat (``repeats``)."""
    return rec[(int(mem[Mem.REC_HEAD]) - 1) % rec.shape[0], R_REP]
