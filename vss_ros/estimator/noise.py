"""The torque noise learnt from the output innovations (covariance matching)."""
from __future__ import annotations

import math

from numba import njit

from vss_ros.estimator.layout import Cfg, Mem

TN_NIS_CLIP = 4.0       # ``learn_torque_noise``: the NIS of one sample counted at most
TN_MAX = math.log(1e4)  # ... and the torque noise's variance raised at most 1e4 times


@njit(cache=True)
def learn_torque_noise(mem, cfg, y, s):
    """Raise the torque noise where the output innovations say it is more than
    ``torque_noise`` (covariance matching, a stochastic approximation of E[NIS] = 1): the
    log of its variance factor moves by ``Ts / torque_noise_learn_time (NIS - 1)`` per
    sample, ``NIS = y^2 / s`` for the output innovation ``y`` and its variance ``s``
    against the reading's own variance ``q^2 / 12`` (the inflation stands for how long the
    error persists, not for its size), the NIS clipped at TN_NIS_CLIP, the factor never
    below 1 (``torque_noise`` is the least the rig has) nor above TN_MAX. Learnt on a
    settled wall only (``change_warmup`` s in contact): a new wall's innovations are its
    misfit, not the rig's noise."""
    if (cfg[Cfg.TN_LEARN_TIME] <= 0.0 or mem[Mem.CONTACT] == 0.0
            or mem[Mem.T_CONTACT] <= cfg[Cfg.CHANGE_WARMUP]):
        return
    step = cfg[Cfg.TS] / cfg[Cfg.TN_LEARN_TIME] * (min(y * y / s, TN_NIS_CLIP) - 1.0)
    mem[Mem.LOG_TN] = min(max(mem[Mem.LOG_TN] + step, 0.0), TN_MAX)
