"""The contact detector's hinge fit: the wall that starts at ``xw0`` fitted to a window of
(r, T_w, r_dot) by least squares over a grid of ``xw0`` (docs/estimator.md, contact)."""
from __future__ import annotations

import math

from numba import njit
import numpy as np

DETECT_SAMPLES = 4      # samples above the threshold in a row that make a contact


@njit(cache=True)
def _hinge_sse(buf, nbuf, L, xc, c, ab):
    """Sum of squared residuals of the least-squares ``T_w = c + max(0, r L - xc) a +
    [r L > xc] b r_dot`` (a > 0, b >= 0: a passive wall) for one ``xc`` [m], the free
    motion's own torque ``c`` [Nm] given."""
    st, s11, s12, s22, s1t, s2t = 0.0, 0.0, 0.0, 0.0, 0.0, 0.0
    for i in range(nbuf):
        t = buf[i, 1] - c
        st += t * t
        d = buf[i, 0] * L - xc
        if d > 0.0:
            v = buf[i, 2]
            s11 += d * d
            s12 += d * v
            s22 += v * v
            s1t += d * t
            s2t += v * t
    det = s11 * s22 - s12 * s12
    if s11 > 0.0 and det > 1e-12 * s11 * s22:
        a = (s22 * s1t - s12 * s2t) / det
        b = (s11 * s2t - s12 * s1t) / det
        if a > 0.0 and b >= 0.0:
            ab[0], ab[1] = a, b
            return st - a * s1t - b * s2t
    ab[1] = 0.0
    if s11 > 0.0 and s1t > 0.0:
        ab[0] = s1t / s11
        return st - s1t * s1t / s11
    ab[0] = 0.0
    return st


@njit(cache=True)
def _free_torque(buf, nbuf, L, xc):
    """The free motion's own torque [Nm] before a wall at ``xc`` [m]: the mean of the
    samples there (0 if none)."""
    nf, sf = 0.0, 0.0
    for i in range(nbuf):
        if buf[i, 0] * L - xc <= 0.0:
            nf += 1.0
            sf += buf[i, 1]
    return sf / nf if nf > 0.0 else 0.0


@njit(cache=True)
def _hinge_scan(buf, nbuf, L, lo, hi, free, sse):
    """``_hinge_sse`` over the grid of ``sse``'s size from ``lo`` to ``hi`` [m], into
    ``sse``; ``free``: with the free motion's own torque (``_free_torque``), else 0.
    Returns the best fit: (xw0 [m], c [Nm], a, b, its residuals' mean square, grid index)."""
    ng = sse.shape[0]
    ab = np.empty(2)
    best, xb, cb, a, b = 0, lo, 0.0, 0.0, 0.0
    for g in range(ng):
        xc = lo + (hi - lo) * g / (ng - 1)
        c = _free_torque(buf, nbuf, L, xc) if free else 0.0
        sse[g] = _hinge_sse(buf, nbuf, L, xc, c, ab)
        if g == 0 or sse[g] < sse[best]:
            best, xb, cb, a, b = g, xc, c, ab[0], ab[1]
    return xb, cb, a, b, max(sse[best], 1e-300) / max(nbuf - 3, 1), best


@njit(cache=True)
def _newest_torque(buf, nbuf, head, L, xc, c, a, b):
    """A hinge's wall torque [Nm], the mean over the ``DETECT_SAMPLES`` newest samples of
    the ring (those the contact was found on); ``head``: the slot written next."""
    nb = buf.shape[0]
    n = min(DETECT_SAMPLES, nbuf)
    s = 0.0
    for m in range(1, n + 1):
        i = (head - m) % nb
        d = buf[i, 0] * L - xc
        s += c + (a * d + b * buf[i, 2] if d > 0.0 else 0.0)
    return s / n


@njit(cache=True)
def hinge_fit(buf, nbuf, head, L, rstep, thr, ncorr):
    """The wall from the detector's window: the least-squares hinge of ``_hinge_sse`` over a
    grid of ``xw0``. ``head``: the ring slot written next, ``thr`` [Nm] the torque the
    contact was found above, ``ncorr`` the samples counted as one (the SVF's output is
    correlated over its delay). Returns (xw0 [m], its std [m], the fit's Kw [N/m] and
    Dw [N s/m], whether the window has a kink); the std is a quarter of the width of the
    region within 2 sigma of the best fit. The hinge is fitted to a free motion without
    torque of its own, unless that wall does not make the contact found (its torque on the
    newest samples below ``thr``) and one on the free motion's own torque does."""
    rmin, rmax = 1e300, -1e300
    for i in range(nbuf):
        rmin = min(rmin, buf[i, 0])
        rmax = max(rmax, buf[i, 0])
    lo, hi = rmin * L - 0.02, rmax * L
    ng = 400
    sse = np.empty(ng)
    xw, c, a, b, sigma2, best = _hinge_scan(buf, nbuf, L, lo, hi, False, sse)
    if _newest_torque(buf, nbuf, head, L, xw, c, a, b) < thr:
        sse_f = np.empty(ng)
        fit = _hinge_scan(buf, nbuf, L, lo, hi, True, sse_f)
        if _newest_torque(buf, nbuf, head, L, fit[0], fit[1], fit[2], fit[3]) >= thr:
            xw, c, a, b, sigma2, best = fit
            sse = sse_f
    first, last = best, best
    for g in range(ng):
        if sse[g] <= sse[best] + 4.0 * sigma2 * ncorr:
            first = min(first, g)
            last = max(last, g)
    std = 0.25 * (hi - lo) * (last - first + 1) / (ng - 1)
    kink = first > 0
    if not kink:            # no kink in the window (contact from the start): the prior rules
        std = 1.0
    return xw, max(std, L * rstep / math.sqrt(12.0)), a / L, b / (L * L), kink
