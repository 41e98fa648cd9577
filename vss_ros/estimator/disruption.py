"""A disruption: a gap in the samples longer than ``disruption_gap`` (docs/estimator.md §10).

Over such a gap the rig did not follow the commands (a device watchdog trip stops the
drives, a re-home moves motor and output by the homing) and the samples after it begin where
the homing left the rig, not where the predictions went. The filter then restarts its
kinematic states (r, r_dot, q1, q2, Kvsa, q1_error) from the first sample after the gap at
their fresh-start widths (``config.initial_state``) and keeps the wall (Kw, Dw, its place:
means and covariance, the variance the gap's predictions gave them); the bookkeeping that
holds samples from before the gap (the record a re-run goes back over, the contact and
change detectors' windows, the drives' velocities) starts afresh. The SVF restarts at rest
on that sample (``restart_slots``), and for ``SETTLE_DELAYS`` of its group delays the filter
takes no SVF reading and no update-law input (``settle_samples``): Kw is learnt again only
from derivatives that no longer remember the jump.
"""
from __future__ import annotations

import math

import numpy as np

from vss_ros.estimator.config import new_memory
from vss_ros.estimator.layout import GLR_BANK, GLR_SLOTS, GLR_WIDTH, Mem, State
from vss_ros.model import P_LEVER
from vss_ros.svf import group_delay, SvfConfig

SETTLE_DELAYS = 4.0     # SVF group delays without its readings after a restart
KEPT = (State.KW, State.DW, State.WALL_REST)
# the memory slots that describe samples before the gap: taken from a fresh memory
FRESH = (Mem.ABOVE, Mem.HIST_HEAD, Mem.HIST_FILL, Mem.REWIND, Mem.REC_FILL, Mem.SEEN,
         Mem.V1, Mem.V2, Mem.V_SET, Mem.Q1_CELL, Mem.PASS, Mem.PERIOD, Mem.PERIOD_SEARCH,
         Mem.GLR_CLOCK, Mem.GLR_ODDS, Mem.GLR_BEST, Mem.GLR_BACK, Mem.GLR_SINCE)


def gap_slots(gap: float, ts: float) -> int:
    """The most sample periods from one sample to the next that are no disruption (``gap``
    [s], the sample time ``ts`` [s]); a step of more slots is one."""
    return int(math.floor(gap / ts + 1e-9))


def restart_slots(missing: np.ndarray, gap: float, ts: float) -> np.ndarray:
    """Indices of the samples that end a disruption: present, after more than
    ``gap_slots`` sample periods since the previous present sample (``missing`` (n,) bool:
    the rows without a reading). The rows before the first reading count as none."""
    have = np.flatnonzero(~np.asarray(missing, dtype=bool))
    if have.size < 2:
        return np.zeros(0, dtype=np.int64)
    return have[1:][np.diff(have) > gap_slots(gap, ts)]


def settle_samples(svf: SvfConfig, ts: float) -> int:
    """Samples after a restart without SVF readings: ``SETTLE_DELAYS`` group delays."""
    return int(math.ceil(SETTLE_DELAYS * group_delay(svf.wn, svf.a) / ts))


def restart_kinematics(x: np.ndarray, P: np.ndarray, mem: np.ndarray, x0: np.ndarray,
                       P0: np.ndarray, phys: np.ndarray) -> None:
    """In place: ``x``, ``P`` from the fresh start (``x0``, ``P0``) but for the wall's states
    (``KEPT``: their means and covariance block as they were), the memory's slots of
    samples before the gap (``FRESH``, the change bank) as a fresh memory has them."""
    keep = np.asarray(KEPT)
    xw, Pw = x[keep].copy(), P[np.ix_(keep, keep)].copy()
    x[:], P[:, :] = x0, P0
    x[keep] = xw
    P[np.ix_(keep, keep)] = Pw
    fresh = new_memory()
    for slot in FRESH:
        mem[slot] = fresh[slot]
    bank = slice(GLR_BANK, GLR_BANK + GLR_SLOTS * GLR_WIDTH)
    mem[bank] = fresh[bank]
    mem[Mem.CONTACT] = 1.0 if x[State.R] * phys[P_LEVER] > x[State.WALL_REST] else 0.0
