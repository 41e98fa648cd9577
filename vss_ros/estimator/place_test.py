"""The test of the rig file's wall place taken as exact (``wall_rest_std`` -1, the default, and
0): beside the filter that takes it as exact runs one that learns it (``learner_config``),
and their Kw are compared by Hausman's test (J. A. Hausman, Specification tests in
econometrics, Econometrica 46(6), 1978): under an exact place both are right and the exact
one is the efficient one, so ``q = Kw_exact - Kw_learnt`` has the variance ``var_learnt -
var_exact`` and ``q^2 / (var_learnt - var_exact)`` is chi-square with 1 degree of freedom.
Beyond ``PLACE_Z`` sd for ``PLACE_TIME`` s in contact, after ``PLACE_WARMUP`` s in contact (a
first contact's place is a hinge fit's, the filter's only after a few swings), the data
reject the place: the estimator says so, with the offset the learner sees, and goes on with
the learner's estimate (docs/estimator.md, the wall place). The test is on the first wall the
learner learnt (a new one before the warm-up ends starts it again, one after it closes the
test; the exact filter's own changes do neither: a wrong place makes them). A place offset
that does not move Kw (a few hundredths of a mm at 14 bit) is no reason to give up the
exact one."""
from __future__ import annotations

import math

import numpy as np

from vss_ros.estimator.config import EstimatorConfig
from vss_ros.rig import Rig

PLACE_TEST_STD = 0.005  # [m] the learner's width when the rig file has none (its wall_rest_std 0)
PLACE_Z = 3.29          # [sd] two-sided 1e-3 of the normal distribution: chi-square 10.8
PLACE_WARMUP = 3.0      # [s] in contact before the test counts
PLACE_TIME = 1.0        # [s] in contact beyond it in a row
VAR_FLOOR = 0.01        # var_learnt - var_exact at least this share of var_learnt


def learner_config(cfg: EstimatorConfig, rig: Rig) -> EstimatorConfig:
    """The learner's tuning: ``cfg`` with the place learnt within the rig file's width (or
    ``PLACE_TEST_STD`` where that is 0)."""
    return cfg.replace(wall_rest_std=rig.wall_rest_std or PLACE_TEST_STD)


def hausman_var(var0: np.ndarray, var1: np.ndarray) -> np.ndarray:
    """The variance of ``Kw_exact - Kw_learnt`` where the place is right: ``var1 - var0``
    (at least ``VAR_FLOOR`` of ``var1``); an exact filter less sure than the learner, as just
    after a change of its own, is taken as independent of it (``var0 + var1``)."""
    return np.where(var0 < var1, np.maximum(var1 - var0, VAR_FLOOR * var1), var0 + var1)


def hausman_z(kw0, var0, kw1, var1) -> np.ndarray:
    """Hausman's statistic as a signed normal deviate: the exact filter's Kw (``kw0``,
    ``var0``) against the learner's (``kw1``, ``var1``)."""
    kw0, var0, kw1, var1 = (np.atleast_1d(np.asarray(a, dtype=float))
                            for a in (kw0, var0, kw1, var1))
    v = hausman_var(var0, var1)
    with np.errstate(invalid='ignore', divide='ignore'):
        z = (kw0 - kw1) / np.sqrt(v)
    return np.where(np.isfinite(z), z, 0.0)


def widened(x0, var0, x1, var1) -> np.ndarray:
    """The exact filter's variance while its place is on trial, widened by the two filters'
    disagreement beyond what a right place explains (``var0 + max(0, d^2 - v)``, ``d = x0 -
    x1``, ``v`` Hausman's variance): where they agree it is the exact one's, where they
    disagree the interval reaches the learner's estimate (a conservative union of the two;
    Uhlmann 2003, covariance union)."""
    x0, var0, x1, var1 = (np.atleast_1d(np.asarray(a, dtype=float))
                          for a in (x0, var0, x1, var1))
    v = hausman_var(var0, var1)
    extra = np.maximum((x0 - x1) ** 2 - v, 0.0)
    return var0 + np.where(np.isfinite(extra), extra, 0.0)


class PlaceTest:
    """The running test: ``feed`` both filters' Kw (mean, variance), the learner's place and
    the contact flag per sample; ``rejected`` (the sample index it was rejected at, counted
    from the first fed) and ``offset`` [m] (the learner's place from the rig file's) once the
    data reject the exact place."""

    def __init__(self, rig: Rig) -> None:
        self.rig = rig
        self.need = max(1, int(round(PLACE_TIME * rig.sample_rate)))
        self.warmup = int(round(PLACE_WARMUP * rig.sample_rate))
        self.touched = 0
        self.starts = 0.0
        self.base: float | None = None
        self.run = 0
        self.fed = 0
        self.rejected: int | None = None
        self.offset = math.nan

    def feed(self, kw0, var0, kw1, var1, place, contact, starts) -> int | None:
        """Samples (arrays or scalars) in order, ``starts`` the walls the learner learnt
        afresh so far (a new wall: the warm-up begins again); the index among these
        at which the place is rejected (None: not in these)."""
        place = np.atleast_1d(place)
        contact = np.atleast_1d(contact).astype(bool)
        starts = np.atleast_1d(starts).astype(float)
        new = np.diff(starts, prepend=self.starts) != 0.0
        self.starts = float(starts[-1])
        touched = np.cumsum(contact)
        if new.any():                   # contact samples since the latest new wall
            last = np.maximum.accumulate(np.where(new, np.arange(new.size), -1))
            since = np.where(last >= 0, touched - np.take(touched, np.maximum(last, 0))
                             + np.take(contact, np.maximum(last, 0)), self.touched + touched)
        else:
            since = self.touched + touched
        self.touched = int(since[-1])
        warm = since > self.warmup
        # the test is on the first wall it warmed up on: a change after it closes the test
        # (a returning soft wall's learnt place trades with its Kw, the exact one does not)
        if self.base is None and warm.any():
            self.base = float(starts[np.argmax(warm)])
        if self.base is not None:
            warm &= starts <= self.base
        beyond = (np.abs(hausman_z(kw0, var0, kw1, var1)) > PLACE_Z) & contact & warm
        run = self.run
        for i, b in enumerate(beyond):
            run = run + 1 if b else 0
            if run >= self.need:
                self.rejected = self.fed + i
                self.offset = float(place[i] - self.rig.wall_rest)
                self.fed += i + 1
                self.run = run
                return i
        self.run = run
        self.fed += beyond.size
        return None
