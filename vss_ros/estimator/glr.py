"""A wall change as a jump in Kw, Dw: the generalised likelihood ratio over a bank of
candidate change points (Willsky and Jones 1976), with a Gaussian prior on the jump and a
change prior per second (the marginal likelihood ratio; docs/estimator.md §5).

Every GLR_SPACING s in contact a candidate starts: "Kw, Dw jumped by an unknown nu here".
The filter keeps running as if nothing changed; a jump at candidate theta would shift its
prediction error by ``Phi nu`` and its innovation by ``G nu = h' Phi nu``, with the
signature ``Phi`` started at the Kw, Dw columns of the identity and carried like the
filter's own error: ``Phi <- (I - K h') Phi`` at each reading, ``Phi <- F Phi`` at each
prediction. Per candidate ``d = sum G' y / S`` and ``C = sum G' G / S``: the jump's
least-squares estimate is ``C^-1 d``, its information ``C``. With the prior
``nu ~ N(0, Sigma0)`` (the prior widths ``kw0_std``, ``dw0_std``) and ``change_rate``
changes a second, the posterior odds of a jump at theta against none are

    O = change_rate GLR_SPACING |I + Sigma0 C|^-1/2 exp(d' (C + Sigma0^-1)^-1 d / 2)

and where the likeliest candidate's odds exceed 1 the jump is taken into the filter at its
posterior: ``x += Phi nu_hat``, ``P += Phi Cnu Phi'``, ``nu_hat = Cnu d``,
``Cnu = (C + Sigma0^-1)^-1``. The bank then starts afresh. The same odds give, until a
change is taken, the posterior chance ``w = O / (1 + O)`` of the likeliest jump; the
covariance given out is the two hypotheses' mixture (``mix_output``).
"""
from __future__ import annotations

import math

from numba import njit

from vss_ros.estimator.layout import Cfg, GLR_BANK, GLR_SLOTS, GLR_TMP, GLR_WIDTH, Mem, State

GLR_SPACING = 0.25      # [s] between candidate change points (the bank: GLR_SLOTS of them)
GLR_HOLD = 0.25         # [s] the likeliest jump's odds stay beyond 1 before it is taken
# a candidate's row in the bank: active, d (2), C (3: 00, 01, 11), Phi (N_STATES x 2)
_ACTIVE, _D, _C, _PHI = 0, 1, 3, 6


@njit(cache=True)
def glr_reset(mem):
    """The bank starts afresh (a wall learnt afresh, a jump taken)."""
    for s in range(GLR_SLOTS):
        mem[GLR_BANK + s * GLR_WIDTH + _ACTIVE] = 0.0
    mem[Mem.GLR_CLOCK] = 0.0
    mem[Mem.GLR_SINCE] = 0.0
    mem[Mem.GLR_ODDS] = -math.inf
    mem[Mem.GLR_BEST] = -1.0


@njit(cache=True)
def glr_reading(mem, i, j, g, K, y, S):
    """One scalar reading ``x[i] + g x[j]`` with innovation ``y``, its variance ``S`` and the
    gain ``K`` the filter applied: each candidate's d, C gather it, its Phi takes the gain."""
    n = K.shape[0]
    for s in range(GLR_SLOTS):
        b = GLR_BANK + s * GLR_WIDTH
        if mem[b + _ACTIVE] == 0.0:
            continue
        p = b + _PHI
        g0 = mem[p + 2 * i] + g * mem[p + 2 * j]
        g1 = mem[p + 2 * i + 1] + g * mem[p + 2 * j + 1]
        mem[b + _D] += g0 * y / S
        mem[b + _D + 1] += g1 * y / S
        mem[b + _C] += g0 * g0 / S
        mem[b + _C + 1] += g0 * g1 / S
        mem[b + _C + 2] += g1 * g1 / S
        for a in range(n):
            mem[p + 2 * a] -= K[a] * g0
            mem[p + 2 * a + 1] -= K[a] * g1


@njit(cache=True)
def glr_predict(mem, F):
    """Each candidate's Phi through the prediction's Jacobian: Phi <- F Phi."""
    n = F.shape[0]
    for s in range(GLR_SLOTS):
        b = GLR_BANK + s * GLR_WIDTH
        if mem[b + _ACTIVE] == 0.0:
            continue
        p = b + _PHI
        for c in range(2):
            # F is the identity but in a few rows: only those change
            for a in (State.R, State.R_DOT, State.KVSA):
                acc = 0.0
                for m in range(n):
                    acc += F[a, m] * mem[p + 2 * m + c]
                mem[GLR_TMP + a] = acc
            for a in (State.R, State.R_DOT, State.KVSA):
                mem[p + 2 * a + c] = mem[GLR_TMP + a]


@njit(cache=True)
def _posterior(mem, b, cfg):
    """(log posterior odds, nu_hat (2), Cnu (3)) of the candidate at ``b``."""
    s0k, s0d = cfg[Cfg.KW0_STD] ** 2, cfg[Cfg.DW0_STD] ** 2
    c00, c01, c11 = mem[b + _C], mem[b + _C + 1], mem[b + _C + 2]
    d0, d1 = mem[b + _D], mem[b + _D + 1]
    # det(I + Sigma0 C) and (C + Sigma0^-1)^-1
    det = (1.0 + s0k * c00) * (1.0 + s0d * c11) - s0k * s0d * c01 * c01
    a00, a11 = c00 + 1.0 / s0k, c11 + 1.0 / s0d
    da = a00 * a11 - c01 * c01
    i00, i01, i11 = a11 / da, -c01 / da, a00 / da
    n0, n1 = i00 * d0 + i01 * d1, i01 * d0 + i11 * d1
    lo = (math.log(cfg[Cfg.CHANGE_RATE] * GLR_SPACING) - 0.5 * math.log(max(det, 1e-300))
          + 0.5 * (d0 * n0 + d1 * n1))
    return lo, n0, n1, i00, i01, i11


@njit(cache=True)
def glr_watch(x, P, cfg, mem):
    """On the posterior: start a candidate every GLR_SPACING s in contact with a wall in
    the model (one learnt afresh from kw0, dw0 once ``change_warmup`` s in contact passed or
    the absence test held it not seen: a wall learnt to be none, not one being learnt);
    where the likeliest candidate's posterior odds stay beyond 1 for GLR_HOLD s, the wall is
    learnt afresh from the likeliest sample near its start (``step``,
    ``rerun.rerun_between``). Returns 1.0 when a change was taken."""
    if cfg[Cfg.CHANGE_RATE] <= 0.0 or mem[Mem.FOUND] == 0.0 or mem[Mem.ABSENT] < 0.0:
        glr_reset(mem)
        return 0.0
    best, best_lo = -1, -math.inf
    for s in range(GLR_SLOTS):
        b = GLR_BANK + s * GLR_WIDTH
        if mem[b + _ACTIVE] == 0.0:
            continue
        lo = _posterior(mem, b, cfg)[0]
        if lo > best_lo:
            best, best_lo = b, lo
    mem[Mem.GLR_ODDS] = best_lo
    mem[Mem.GLR_BEST] = best
    mem[Mem.GLR_SINCE] = mem[Mem.GLR_SINCE] + cfg[Cfg.TS] if best_lo > 0.0 else 0.0
    if mem[Mem.GLR_SINCE] >= GLR_HOLD:
        # a change, the odds beyond 1 for GLR_HOLD s (the data after the change place
        # it): learnt afresh from its likeliest sample near the candidate's start
        back = mem[Mem.SAMPLES] - mem[best + _ACTIVE]
        mem[Mem.CHANGES] += 1.0
        mem[Mem.STARTS] += 1.0
        mem[Mem.GLR_BACK] = max(back, 1.0)
        mem[Mem.REWIND] = -1.0
        glr_reset(mem)
        return 1.0
    if mem[Mem.CONTACT] == 0.0 or (mem[Mem.RELEARNT] > 0.0 and mem[Mem.UNSEEN] == 0.0
                                   and mem[Mem.T_CONTACT] < cfg[Cfg.CHANGE_WARMUP]):
        return 0.0
    mem[Mem.GLR_CLOCK] -= cfg[Cfg.TS]
    if mem[Mem.GLR_CLOCK] > 0.0:
        return 0.0
    mem[Mem.GLR_CLOCK] += GLR_SPACING
    # the oldest (or a free) slot takes the new candidate
    s = int(mem[Mem.GLR_NEXT]) % GLR_SLOTS
    mem[Mem.GLR_NEXT] = (s + 1) % GLR_SLOTS
    b = GLR_BANK + s * GLR_WIDTH
    for k in range(GLR_WIDTH):
        mem[b + k] = 0.0
    mem[b + _ACTIVE] = mem[Mem.SAMPLES]      # its start (>= 1: the sample count)
    mem[b + _PHI + 2 * State.KW] = 1.0
    mem[b + _PHI + 2 * State.DW + 1] = 1.0
    return 0.0


@njit(cache=True)
def mix_output(x_post, P_post, cfg, mem):
    """The estimate given out as the mixture of "no change" and the likeliest jump not yet
    taken (posterior chance ``w``): Kw, Dw move by ``w Phi nu_hat``, their variances gain
    ``w Phi Cnu Phi' + w (1 - w) (Phi nu_hat)^2``."""
    b = int(mem[Mem.GLR_BEST])
    lo = mem[Mem.GLR_ODDS]
    if b < 0 or not lo > -30.0:
        return
    _, n0, n1, i00, i01, i11 = _posterior(mem, b, cfg)
    w = 1.0 / (1.0 + math.exp(-lo))
    p = b + _PHI
    for j in (State.KW, State.DW):
        f0, f1 = mem[p + 2 * j], mem[p + 2 * j + 1]
        nu = f0 * n0 + f1 * n1
        v = f0 * f0 * i00 + 2.0 * f0 * f1 * i01 + f1 * f1 * i11
        x_post[j] = max(x_post[j] + w * nu, 0.0)      # a passive wall
        P_post[j, j] += w * v + w * (1.0 - w) * nu * nu
