"""State variable filter (docs/model.md §2.1): filtered signals and their first three derivatives.

``H(s) = Wn^4 / (s^2 + 2 a Wn s + Wn^2)^2``, realised in controllable canonical form whose
states are the filtered signal and its derivatives 1 to 3, and discretised exactly with a
zero-order hold (matrix exponential). Several channels share one filter (columns).
"""
from __future__ import annotations

from dataclasses import dataclass
import math

from numba import njit
import numpy as np
from scipy.linalg import expm

from vss_ros.tunable import tunable, validate

ORDER = 4
CHANNELS = ('r', 'q1', 'q2')
SVF_NAMES = tuple(f'{c}{d}' for c in CHANNELS for d in ('', '_dot', '_ddot', '_dddot'))


def flatten(states: np.ndarray) -> np.ndarray:
    """(4, 3) states -> the 12 values labelled ``SVF_NAMES`` (channel-major)."""
    return np.asarray(states).T.reshape(-1)


def unflatten(values) -> np.ndarray:
    """Inverse of ``flatten``."""
    return np.asarray(values, dtype=np.float64).reshape(len(CHANNELS), ORDER).T.copy()


@dataclass(frozen=True)
class SvfConfig:
    """SVF tuning: bandwidth ``wn`` [rad/s] and damping ratio ``a``."""

    wn: float = tunable(2.0 * math.pi * 15.0, 'rad/s', 1.0, 1e4, 'SVF bandwidth Wn')
    a: float = tunable(0.9, '-', 0.05, 5.0, 'SVF damping ratio a', name='svf_damping')

    def __post_init__(self) -> None:
        validate(self)


def continuous_matrices(wn: float, a: float) -> tuple[np.ndarray, np.ndarray]:
    """(A, B) of the 4th-order SVF; ``wn`` [rad/s], ``a`` damping ratio [-]."""
    if not (np.isfinite(wn) and wn > 0.0):
        raise ValueError(f'SVF bandwidth Wn must be a finite number > 0 rad/s, got {wn!r}')
    if not (np.isfinite(a) and a > 0.0):
        raise ValueError(f'SVF damping a must be a finite number > 0, got {a!r}')
    # (s^2 + 2 a wn s + wn^2)^2 = s^4 + c3 s^3 + c2 s^2 + c1 s + c0
    c3 = 4.0 * a * wn
    c2 = (2.0 + 4.0 * a * a) * wn * wn
    c1 = 4.0 * a * wn ** 3
    c0 = wn ** 4
    A = np.zeros((ORDER, ORDER))
    A[0, 1] = A[1, 2] = A[2, 3] = 1.0
    A[3] = [-c0, -c1, -c2, -c3]
    B = np.array([0.0, 0.0, 0.0, c0])
    return A, B


def discretise(wn: float, a: float, ts: float) -> tuple[np.ndarray, np.ndarray]:
    """Zero-order-hold (Ad, Bd) for sample time ``ts`` [s]."""
    if not (np.isfinite(ts) and ts > 0.0):
        raise ValueError(f'sample time must be > 0 s, got {ts!r}')
    A, B = continuous_matrices(wn, a)
    M = np.zeros((ORDER + 1, ORDER + 1))
    M[:ORDER, :ORDER] = A * ts
    M[:ORDER, ORDER] = B * ts
    E = expm(M)
    return E[:ORDER, :ORDER].copy(), E[:ORDER, ORDER].copy()


def group_delay(wn: float, a: float) -> float:
    """Low-frequency group delay [s] of the continuous filter: 4 a / Wn.

    The discrete filter's row k (states after taking in sample k) lags the input at t(k) by
    ``4 a / Wn - Ts / 2``: the zero-order hold costs half a sample, the step gains one.
    """
    return 4.0 * a / wn


@njit(cache=True)
def svf_step(X: np.ndarray, Ad: np.ndarray, Bd: np.ndarray, u: np.ndarray) -> None:
    """Advance the filter states in place: ``X <- Ad X + Bd u`` (X is 4 x channels).

    A NaN input (missing sample) holds the last input, i.e. the filter keeps running on
    the zero-order hold of the previous sample, which ``u`` then must already contain.
    """
    n = X.shape[1]
    tmp = np.empty(ORDER)
    for c in range(n):
        for i in range(ORDER):
            acc = Bd[i] * u[c]
            for j in range(ORDER):
                acc += Ad[i, j] * X[j, c]
            tmp[i] = acc
        for i in range(ORDER):
            X[i, c] = tmp[i]


@njit(cache=True)
def svf_run(Ad: np.ndarray, Bd: np.ndarray, U: np.ndarray) -> np.ndarray:
    """Filter whole signals: ``U`` is (samples, channels); returns (samples, 4, channels).

    Output row k holds the states after taking in sample k, starting at rest on U[0].
    """
    n, nch = U.shape
    X = np.zeros((ORDER, nch))
    X[0, :] = U[0, :]
    out = np.empty((n, ORDER, nch))
    for k in range(n):
        svf_step(X, Ad, Bd, U[k])
        out[k] = X
    return out


def svf_segments(Ad: np.ndarray, Bd: np.ndarray, U: np.ndarray,
                 starts: np.ndarray) -> np.ndarray:
    """``svf_run`` restarted at rest on each row of ``starts`` (the samples that end a
    disruption, ``estimator.disruption.restart_slots``): (samples, 4, channels)."""
    edges = [0, *[int(k) for k in starts if 0 < k < U.shape[0]], U.shape[0]]
    return np.concatenate([svf_run(Ad, Bd, np.ascontiguousarray(U[a:b]))
                           for a, b in zip(edges, edges[1:])])


@dataclass
class StateVariableFilter:
    """Streaming SVF over ``channels`` signals; ``step(u)`` returns (4, channels)."""

    wn: float
    a: float
    ts: float
    channels: int = 1

    def __post_init__(self) -> None:
        self.Ad, self.Bd = discretise(self.wn, self.a, self.ts)
        self.X = np.zeros((ORDER, self.channels))
        self._started = False

    def retune(self, wn: float, a: float) -> None:
        """Change Wn, a live; the states (signal and derivatives) carry over."""
        self.Ad, self.Bd = discretise(wn, a, self.ts)
        self.wn, self.a = wn, a

    def reset(self) -> None:
        self.X[:] = 0.0
        self._started = False

    def step(self, u: np.ndarray) -> np.ndarray:
        u = np.asarray(u, dtype=np.float64).reshape(self.channels)
        if not self._started:
            self.X[:] = 0.0
            self.X[0] = u
            self._started = True
        svf_step(self.X, self.Ad, self.Bd, u)
        return self.X.copy()


class GridSvf:
    """A streaming SVF fed on the rig's sample grid, as the offline replay feeds it.

    Samples are numbered by their slot on the grid (``round((t - t0) / Ts)``). A slot that
    never came holds the last input, and so does a non-finite value in a channel (the
    replay's ``hold_missing``): the filter's time stays on the grid and live equals offline.
    A slot more than ``restart_after`` slots after the last one ends a disruption
    (``estimator.disruption``): the filter restarts at rest on it, as the replay's
    ``svf_segments``.
    """

    def __init__(self, filt: StateVariableFilter, restart_after: int | None = None) -> None:
        self.filter = filt
        self.restart_after = restart_after
        self.reset()

    def reset(self) -> None:
        self.filter.reset()
        self.last_k: int | None = None
        self.last_u = np.zeros(self.filter.channels)

    def step(self, k: int, u: np.ndarray) -> np.ndarray | None:
        """States (4, channels) after slot ``k``; None if ``k`` is not after the last slot."""
        if self.last_k is not None:
            if k <= self.last_k:
                return None
            if self.restart_after is not None and k - self.last_k > self.restart_after:
                self.filter.reset()
            else:
                for _ in range(k - self.last_k - 1):
                    self.filter.step(self.last_u)
        u = np.asarray(u, dtype=np.float64)
        self.last_u = np.where(np.isfinite(u), u, self.last_u)
        self.last_k = k
        return self.filter.step(self.last_u)
