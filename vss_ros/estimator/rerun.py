"""Re-runs over the filter's record of its last samples: a contact found in the data run
again from where it began with the wall in the model, a change from its likeliest sample
with the wall learnt afresh (maximum likelihood over candidate change points), and a slow
contact's second pass linearised about the estimate at hand (docs/estimator.md)."""
from __future__ import annotations

import math

from numba import njit
import numpy as np

from vss_ros.estimator.layout import Cfg, Mem, R_P, R_U, R_UL, R_X, R_Z, State
from vss_ros.estimator.predict import ekf_predict
from vss_ros.estimator.restart import place_wall, restart_output, restart_wall
from vss_ros.estimator.update import ekf_update
from vss_ros.update_law import N_UL

CHANGE_CANDIDATES = 32   # most change points tried when a change is detected
RELIN_AFTER = 1.0       # [s] a found contact's Kw took to be known before its second pass
RELIN_SPAN = 10.0       # [s] of samples recorded for it (a contact longer ago: no second pass)


@njit(cache=True)
def restore(x, P, rec, k):
    """The prior recorded at ring slot ``k``."""
    n = x.shape[0]
    for i in range(n):
        x[i] = rec[k, R_X + i]
        for j in range(n):
            P[i, j] = rec[k, R_P + i * n + j]


@njit(cache=True)
def rerun(x, P, rec, h, back, restart_at, cfg, phys, qc, mem, buf):
    """Run the recorded samples from ``back`` samples ago up to this one (ring slot ``h``)
    again from ``x``, ``P``; the wall is learnt afresh (``restart_wall``) at ``restart_at``
    samples ago (-1: not). Returns the log-likelihood of the innovations (up to a constant)."""
    nr = rec.shape[0]
    zz, uu, ll = np.empty(4), np.empty(4), np.empty(N_UL)
    y, sv = np.empty(5), np.empty(5)
    loglik = 0.0
    for b in range(back, -1, -1):
        if b == restart_at:
            restart_wall(x, P, cfg, mem)
            restart_output(x, P, cfg)
        k = (h - b) % nr
        for i in range(4):
            zz[i] = rec[k, R_Z + i]
        for i in range(4):
            uu[i] = rec[k, R_U + i]
        for i in range(N_UL):
            ll[i] = rec[k, R_UL + i]
        ekf_update(x, P, zz, cfg, phys, mem, y, sv)
        for i in range(5):
            if not math.isnan(y[i]):
                loglik -= 0.5 * (y[i] * y[i] / sv[i] + math.log(sv[i]))
        ekf_predict(x, P, uu, ll, cfg, phys, qc, mem, buf)
    return loglik


@njit(cache=True)
def reach(mem, buf):
    """The recorded samples a detection's re-run may go back over: the contact detector's
    window and a little more (the record is longer for ``relinearise``; a change searched
    over more of it cost 32 re-runs of as many samples)."""
    return min(int(mem[Mem.REC_FILL]), buf.shape[0] + 16)


@njit(cache=True)
def rerun_changed(x, P, rec, h, back_run, cfg, phys, qc, mem, buf):
    """A changed (or vanished) wall, or a gone one back, detected ``back_run`` samples
    after the change (a run of samples and the SVF's delay): the samples since are run again
    with the wall learnt afresh from the sample it most likely changed at, the change point's
    maximum-likelihood estimate among candidates from the run's start back to three SVF
    delays before it (at most CHANGE_CANDIDATES): the recorded samples are run again from the
    earliest candidate, the old wall kept up to the candidate and learnt afresh from it, and
    the candidate whose innovations are likeliest wins."""
    d = int(math.ceil(cfg[Cfg.SVF_DELAY] / cfg[Cfg.TS]))
    fill = reach(mem, buf)
    hi = min(back_run + 2 * d, fill - 1)
    lo = max(min(back_run - d, hi), 0)
    rerun_between(x, P, rec, h, hi, lo, cfg, phys, qc, mem, buf)


@njit(cache=True)
def _rerun_from(x, P, rec, h, hi, c, cfg, phys, qc, mem, buf, mem0, buf0, k_hi):
    """``rerun`` with the change at ``c`` samples back, from the memory, buffers and filter
    state saved before the search (``mem0``, ``buf0``, record ``k_hi``); its log-likelihood."""
    mem[:] = mem0
    buf[:, :] = buf0
    restore(x, P, rec, k_hi)
    return rerun(x, P, rec, h, hi, c, cfg, phys, qc, mem, buf)


@njit(cache=True)
def rerun_between(x, P, rec, h, hi, lo, cfg, phys, qc, mem, buf):
    """``rerun_changed``'s search: the change point among the samples ``hi`` to ``lo``
    back (at most CHANGE_CANDIDATES of them, then every sample within a stride of the
    likeliest), the likeliest re-run kept."""
    nr = rec.shape[0]
    stride = max(1, (hi - lo + CHANGE_CANDIDATES) // CHANGE_CANDIDATES)
    mem[Mem.SEEN] = 0.0
    mem0, buf0 = mem.copy(), buf.copy()
    k_hi = (h - hi) % nr
    best, best_ll = hi, -math.inf
    for c in range(hi, lo - 1, -stride):
        ll = _rerun_from(x, P, rec, h, hi, c, cfg, phys, qc, mem, buf, mem0, buf0, k_hi)
        if ll > best_ll:
            best, best_ll = c, ll
    coarse = best
    for c in range(min(coarse + stride - 1, hi), max(coarse - stride, lo - 1), -1):
        if c == coarse:
            continue
        ll = _rerun_from(x, P, rec, h, hi, c, cfg, phys, qc, mem, buf, mem0, buf0, k_hi)
        if ll > best_ll:
            best, best_ll = c, ll
    _rerun_from(x, P, rec, h, hi, best, cfg, phys, qc, mem, buf, mem0, buf0, k_hi)
    mem[Mem.REWIND] = 0.0           # (a detection within the re-run: of samples done now)
    mem[Mem.GLR_BACK] = 0.0


@njit(cache=True)
def relinearise(x, P, rec, h, cfg, phys, qc, mem, buf):
    """A found contact's second pass: once its Kw is known to a third
    (``update.PLACE_HOLD_Z``), if that took more than RELIN_AFTER s, the samples since the
    contact are run again from the same prior (the wall learnt afresh at the prior widths,
    the place at the contact's width) but linearised about the estimate at hand instead of
    the contact's hinge fit. The wall force ``Kw (r L - xw0)`` is a product of two unknowns,
    and the trade between them that P carries is built from the linearisation of the moment:
    a contact learnt slowly keeps the wrong trade without it. A contact learnt quickly gets
    none (at the release the estimate is no better a point than the hinge fit)."""
    mem[Mem.PASS] = -1.0
    back = int(mem[Mem.SAMPLES] - 1.0 - mem[Mem.CONTACT_SAMPLE])      # samples back to the contact
    if back >= int(mem[Mem.REC_FILL]) - 1 or back * cfg[Cfg.TS] < RELIN_AFTER:
        return
    kw, dw, xw = x[State.KW], x[State.DW], x[State.WALL_REST]
    restore(x, P, rec, (h - back) % rec.shape[0])
    place_wall(x, P, mem, xw, mem[Mem.CONTACT_PLACE_VAR], kw, dw, cfg)
    mem[Mem.PLACE_FREE] = mem[Mem.CONTACT_PLACE_FREE]   # the place as free as at the contact
    rerun(x, P, rec, h, back, -1, cfg, phys, qc, mem, buf)
