"""TODO."""
from __future__ import annotations

import math

from numba import njit

from vss_ros.estimator.layout import Cfg, Mem

TN_NIS_CLIP = 4.0       # ``learn_torque_noise``: the NIS of one sample counted at most


TN_MAX = math.log(1e4)  # ... and the torque noise's variance raised at most 1e4 times


@njit(cache=True)
def learn_torque_noise(mem, cfg, y, s):
    """Raise the torque noise where the output innovations say it is more than
    ``torque_noise`` (covariance matching, as a stochastic approximation of E[NIS] = 1):
    the log of its variance factor moves by ``Ts / torque_noise_learn_time (NIS - 1)``,
    ``NIS = y^2 / s`` for the output innovation ``y`` and its variance ``s``,
    per sample, the NIS clipped at TN_NIS_CLIP, the factor never below 1 (``torque_noise``
    is the least the rig has) nor above TN_MAX. The NIS is the innovation's against the
    prediction's variance and the reading's own, ``q^2 / 12`` (``ekf_update``), not the
    inflated one: the inflation stands for how long the error persists (its information),
    not for its size, and with it the NIS is 0.03 at 10 bit where the noise is right (0.9
    without). Learnt on a settled wall only (``change_warmup`` s in contact): a new or
    changed wall's innovations are its misfit, not the rig's noise.

    With more unmodelled torque than assumed the filter was sure of too little noise, and
    its fading read the innovations as a changing wall: a plant with 6 mNm/sqrt(Hz) for the
    default 2 (``benchmarks/noise_model.py``), 14 bit, 200 Hz, Kw ran away on two motions of
    three (-100 %, Dw 9000 N s/m; now -0.04 %, covered 94 %); the walls of ``tracking.py
    --false-changes`` with that torque re-learnt 113 times in 64 minutes (now 0); random rigs
    (``benchmarks/unseen.py --torque 0.006``) Kw covered >= 90 % of the time on 73 and
    74 of 120 (now 94 and 97; 112 with ``torque_noise`` 6 given). Learnt over 5 s instead
    of 1: 81 of 120; with the inflated variance, from the samples it does not inflate: 75.
    The quiet benchmarks' NIS so taken stays below 1 (0.5-0.6 at 14 bit, 0.9 at 10 bit),
    and they are as they were but for the 10-bit Dw, whose point estimate moves within
    its wide interval (benchmarks/accuracy.py, Kvsa 400: 2.63 [-4.6, 9.8] -> 6.18 [-1.6,
    13.9] for 2; with the parasitic effects the factor rises there, to 3 mNm/sqrt(Hz)).
    """
    if cfg[Cfg.TN_LEARN_TIME] <= 0.0 or mem[Mem.CONTACT] == 0.0 or mem[Mem.T_CONTACT] <= cfg[Cfg.CHANGE_WARMUP]:
        return
    step = cfg[Cfg.TS] / cfg[Cfg.TN_LEARN_TIME] * (min(y * y / s, TN_NIS_CLIP) - 1.0)
    mem[Mem.LOG_TN] = min(max(mem[Mem.LOG_TN] + step, 0.0), TN_MAX)
