"""Kalman-filter algebra shared by the update and the mechanisms: the Joseph-form scalar
update with gain masks, the projection of a state onto a bound along the covariance, and
the scaling of one state's row and column (filterpy's vocabulary: x, P, y, S, K)."""
from __future__ import annotations

from numba import njit
import numpy as np

from vss_ros.estimator.layout import State

# ``pair_update``'s gain masks: the place's alone; all three wall states'
FREEZE_PLACE, FREEZE_WALL = 1, 2


@njit(cache=True)
def scalar_update(x, P, j, y, R, freeze, K):
    """Direct-state measurement of state j (``pair_update`` with h = e_j)."""
    return pair_update(x, P, j, j, 0.0, y, R, freeze, K)


@njit(cache=True)
def pair_update(x, P, i, j, g, y, R, freeze, K):
    """Measurement of ``x[i] + g x[j]``: Joseph-form update, in place.

    h = e_i + g e_j, so S = h' P h + R and K = P h / S. The Joseph form
    P <- (I - K h') P (I - K h')' + K R K' stays symmetric PSD in floating point and is
    valid for any gain, which lets us zero the wall entries of K: ``freeze`` FREEZE_WALL
    out of contact (Kw, Dw and the place), FREEZE_PLACE the place alone
    (``PLACE_HOLD_Z``), 0 none.
    """
    n = x.shape[0]
    ph = np.empty(n)
    for a in range(n):
        ph[a] = P[a, i] + g * P[a, j]
    S = ph[i] + g * ph[j] + R
    for a in range(n):
        K[a] = ph[a] / S
    K[State.Q1_ERROR] = 0.0            # considered, not estimated (``_q1_cell``)
    if freeze >= FREEZE_PLACE:
        K[State.WALL_REST] = 0.0
        if freeze == FREEZE_WALL:
            K[State.KW] = 0.0
            K[State.DW] = 0.0
    for a in range(n):
        x[a] += K[a] * y
    for a in range(n):
        for b in range(n):
            P[a, b] = P[a, b] - K[a] * ph[b] - ph[a] * K[b] + K[a] * K[b] * S
    return S


@njit(cache=True)
def project_state(x, P, j, bound):
    """Move the wall parameter ``x[j]`` onto ``bound`` along the covariance (the
    constrained least-squares estimate): the other wall parameter (Kw or Dw), correlated
    with it, moves with it; the output states are left as the update put them (moved too,
    they lose what the reading told them)."""
    d = x[j] - bound
    pjj = P[j, j]
    if pjj > 0.0:
        for a in (State.KW, State.DW):
            x[a] -= P[a, j] / pjj * d
    x[j] = bound


@njit(cache=True)
def scale_state(P, j, g):
    """P <- D P D with D = ``g`` on state ``j``: its variance g^2 times, its covariances with
    the other states g times (the correlations kept)."""
    for i in range(P.shape[0]):
        P[i, j] *= g
        P[j, i] *= g
