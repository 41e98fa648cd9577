"""TODO."""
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
    """A changed (or vanished) wall, or a gone one back, detected ``back_run`` samples after
    the change (a run of samples and the SVF's delay): re-run the samples since the change
    with the wall learnt afresh from the sample it most likely changed at. That sample is
    found by likelihood: the recorded samples are run again from the earliest candidate,
    the old wall kept up to the candidate and learnt afresh from it, for candidates from the
    run's start back to three SVF delays before it (at most ``CHANGE_CANDIDATES``); the one
    whose innovations are likeliest wins (the change point's maximum-likelihood estimate).
    Before, the restart was one SVF delay before the run, often a few samples before the
    change: the old wall's samples, taken in by a fresh Kw, Dw, left Dw at 100 +- 13 for a
    true 2 after a 1000 -> 200 N/m step at 10 bit (a fresh start ten samples before the step:
    Dw 18-23 and 17-21 s to 2 %; on the step itself: Dw 2-3 and 3.7 s)."""
    nr = rec.shape[0]
    d = int(math.ceil(cfg[Cfg.SVF_DELAY] / cfg[Cfg.TS]))
    fill = reach(mem, buf)
    hi = min(back_run + 2 * d, fill - 1)
    lo = max(min(back_run - d, hi), 0)
    stride = max(1, (hi - lo + CHANGE_CANDIDATES) // CHANGE_CANDIDATES)
    mem[Mem.RUN] = 0.0
    mem[Mem.SEEN] = 0.0
    mem0, buf0 = mem.copy(), buf.copy()
    k_hi = (h - hi) % nr
    best, best_ll = hi, -math.inf
    for c in range(hi, lo - 1, -stride):
        mem[:] = mem0
        buf[:, :] = buf0
        restore(x, P, rec, k_hi)
        ll = rerun(x, P, rec, h, hi, c, cfg, phys, qc, mem, buf)
        if ll > best_ll:
            best, best_ll = c, ll
    mem[:] = mem0
    buf[:, :] = buf0
    restore(x, P, rec, k_hi)
    rerun(x, P, rec, h, hi, best, cfg, phys, qc, mem, buf)
    mem[Mem.REWIND] = 0.0           # (a detection within the re-run: of samples done now)


@njit(cache=True)
def relinearise(x, P, rec, h, cfg, phys, qc, mem, buf):
    """A found contact's second pass: once its Kw is known to a third (``PLACE_HOLD_Z``),
    if that took more than RELIN_AFTER s, the samples since the contact are run again from
    the same prior (the wall learnt afresh at the prior widths, the place at the contact's
    width) but linearised about the estimate at hand instead of the contact's hinge fit.

    The wall force ``Kw (r L - xw0)`` is a product of two unknowns, and the trade between
    them that P carries is built from the linearisation about the estimates of the moment.
    A contact learnt slowly was linearised for seconds about a Kw and a place far from the
    truth, and its covariance kept the wrong trade: on the independent plant's second
    multi-sine (10 bit, a wall 5 mm beyond the rig file's place, contacts 1-4 mm deep, the
    window of the contact without a kink so the place started at the prior's 10 +- 10 mm)
    Kw was known to a third 5 s after the contact, at 535 +- 176 N/m, and ended at 664 +- 118
    N/m for 1000 (covered 11 % of the time); with the second pass 770 +- 193 (covered 98 %),
    the same wall 1 mm beyond it -2.7 -> +1.5 %. A contact learnt quickly gets none: at the
    release (0.03-0.3 s after the contact on the random rigs of ``benchmarks/unseen.py``)
    the estimate is no better a point than the hinge fit (a second pass there moved the
    share of time covered both ways: 0 / 19 / 77 / 89 -> 25 / 68 / 95 / 100 % on four draws,
    100 / 100 / 100 -> 70 / 87 / 95 % on three others)."""
    mem[Mem.PASS] = -1.0
    back = int(mem[Mem.SAMPLES] - 1.0 - mem[Mem.CONTACT_SAMPLE])      # samples back to the contact
    if back >= int(mem[Mem.REC_FILL]) - 1 or back * cfg[Cfg.TS] < RELIN_AFTER:
        return
    kw, dw, xw = x[State.KW], x[State.DW], x[State.WALL_REST]
    restore(x, P, rec, (h - back) % rec.shape[0])
    place_wall(x, P, mem, xw, mem[Mem.CONTACT_PLACE_VAR], kw, dw, cfg)
    mem[Mem.PLACE_FREE] = mem[Mem.CONTACT_PLACE_FREE]         # the place as free (or held) as at the contact
    rerun(x, P, rec, h, back, -1, cfg, phys, qc, mem, buf)
