"""Sample alignment: joint samples, SVF outputs and commands onto the rig's sample grid.

The estimator takes one step per slot of the sample grid, ``t(k) = t0 + k Ts`` (``t0`` the
first sample's stamp), in slot order, whatever order and grouping the inputs arrive in.
Inputs are matched by stamp, never by arrival order, so a live run steps the same samples
with the same commands and SVF outputs as the offline replay of its recording.

The rules:

- a stamp ``t`` [s] belongs to slot ``round((t - t0) * sample_rate)``; a sample for a slot
  already stepped, or with a non-finite value, is refused, and a later sample for a slot
  not yet stepped replaces the earlier one;
- slot ``k`` is stepped once a later slot has a sample; without a sample of its own it is a
  step without measurement (``z`` None: predict only);
- the command acting over ``[t(k), t(k+1))`` is the last one stamped at or before
  ``t(k) + command_shift`` (``pipeline.command_index``, zeros before the first); slot ``k``
  waits until that command is final: a command stamped after ``t(k) + command_shift`` has
  come (commands are sent in stamp order), or ``command_wait`` later slots have a sample;
  when none has come at all by then, the aligner stops waiting for commands until one does;
- the SVF output of a sample comes from a filter run here over the samples in slot order,
  or, without one, from ``add_svf``: a sample waits for it up to ``svf_wait`` later slots
  and is stepped without it (``svf`` None) after that.

Units: stamps [s], ``sample_rate`` [Hz], ``command_shift`` [s], waits [samples]; samples
``z`` in the filter's channel order (``svf.CHANNELS``: r [rad], q1 [m], q2 [rad]), commands
``u`` = (u1 [m/s], u2 [rad/s]), SVF outputs (4, 3): derivatives 0 to 3 by channel.
"""
from __future__ import annotations

from bisect import bisect_right
from dataclasses import dataclass
from typing import NamedTuple, Protocol

import numpy as np

KEEP_COMMANDS = 4096         # commands kept (a few seconds); half are dropped when exceeded


class SlotFilter(Protocol):
    """A filter stepped on the sample grid (``svf.GridSvf``)."""

    def step(self, k: int, u: np.ndarray) -> np.ndarray | None:
        """Output (4, channels) after slot ``k``; None if ``k`` is not after the last."""

    def reset(self) -> None:
        """Back to the state before the first slot."""


class AlignedStep(NamedTuple):
    """One step of the estimator, on slot ``k``.

    Attributes
    ----------
    k : slot on the grid [samples from the first].
    t : [s] the slot's time, ``t0 + k Ts``.
    z : the sample (channels), or None: no sample for this slot (predict only).
    u : (2,) the command acting over ``[t, t + Ts)`` (u1 [m/s], u2 [rad/s]).
    svf : (4, 3) the sample's SVF output, or None: none (no sample, or it did not come).
    """

    k: int
    t: float
    z: np.ndarray | None
    u: np.ndarray
    svf: np.ndarray | None


@dataclass
class AlignmentCounts:
    """Inputs not taken as a recording has them (counts since the last reset).

    Attributes
    ----------
    missing_samples : slots stepped without a sample (predict only).
    missing_svf : samples stepped without an SVF output.
    late_svf : SVF outputs for a slot already stepped (dropped).
    late_command : times a slot's wait for its command ran out (``command_wait``).
    refused : samples for a slot already stepped or non-finite, and non-finite commands.
    """

    missing_samples: int = 0
    missing_svf: int = 0
    late_svf: int = 0
    late_command: int = 0
    refused: int = 0


class SampleAligner:
    """Puts samples, SVF outputs and commands in step order on the sample grid.

    Each ``add_*`` returns the steps its input completes, in slot order (often none, or
    several after a burst or a late input).

    Parameters
    ----------
    sample_rate : [Hz] of the grid (``Rig.sample_rate``).
    command_shift : [s] added to a slot's time to find its command
        (``pipeline.command_shift``).
    svf_filter : filter giving each sample's SVF output (``svf.GridSvf``), reset with the
        aligner; None: the outputs come from ``add_svf``.
    svf_wait : [samples] later slots a sample waits for its SVF output (no filter only).
    command_wait : [samples] later slots a sample waits for its command to be final.
    """

    def __init__(self, sample_rate: float, command_shift: float, *,
                 svf_filter: SlotFilter | None = None, svf_wait: int = 2,
                 command_wait: int = 10) -> None:
        self.sample_rate = sample_rate
        self.ts = 1.0 / sample_rate
        self.command_shift = command_shift
        self.filter = svf_filter
        self.svf_wait = svf_wait            # both may be changed between inputs
        self.command_wait = command_wait
        self.reset()

    def reset(self) -> None:
        """Forget all inputs and counts (and reset the filter): the next sample starts a
        new grid."""
        self.t0: float | None = None
        self.next_slot = 0
        self.max_slot = -1
        self.samples: dict[int, np.ndarray] = {}
        self.svf: dict[int, np.ndarray] = {}
        self.cmd_t: list[float] = []
        self.cmd_u: list[np.ndarray] = []
        self.commands_come = True
        self.counts = AlignmentCounts()
        if self.filter is not None:
            self.filter.reset()

    def slot(self, t: float) -> int:
        """Slot of stamp ``t`` [s]; the first stamp seen sets the grid's origin."""
        if self.t0 is None:
            self.t0 = t
        return int(round((t - self.t0) * self.sample_rate))

    # inputs ------------------------------------------------------------------------------
    def add_sample(self, t: float, z: np.ndarray) -> list[AlignedStep]:
        """A sample ``z`` stamped ``t`` [s]; returns the steps it completes.

        Refused (counted) for a slot already stepped or with a non-finite value.
        """
        z = np.asarray(z, dtype=np.float64)
        k = self.slot(t)
        if k < self.next_slot or not np.isfinite(z).all():
            self.counts.refused += 1
            return []
        self.samples[k] = z
        self.max_slot = max(self.max_slot, k)
        return self.drain()

    def add_svf(self, t: float, svf: np.ndarray) -> list[AlignedStep]:
        """The SVF output (4, 3) for the sample stamped ``t`` [s]; returns the steps it
        completes.

        Dropped before the first sample, and for a slot already stepped (counted). With a
        filter the filter's outputs are used, not these.
        """
        if self.t0 is None:
            return []
        k = self.slot(t)
        if k < self.next_slot:
            self.counts.late_svf += 1
            return []
        self.svf[k] = np.asarray(svf, dtype=np.float64)
        return self.drain()

    def add_command(self, t: float, u: np.ndarray, drain: bool = True) -> list[AlignedStep]:
        """The command ``u`` (u1 [m/s], u2 [rad/s]) stamped ``t`` [s]; returns the steps it
        completes (none with ``drain`` False: it is only stored).

        Refused (counted) if non-finite. Kept in stamp order, whatever the arrival order.
        """
        u = np.asarray(u, dtype=np.float64)
        if not np.isfinite(u).all():
            self.counts.refused += 1
            return []
        i = bisect_right(self.cmd_t, t)
        self.cmd_t.insert(i, t)
        self.cmd_u.insert(i, u)
        if len(self.cmd_t) > KEEP_COMMANDS:
            del self.cmd_t[:KEEP_COMMANDS // 2], self.cmd_u[:KEEP_COMMANDS // 2]
        self.commands_come = True
        return self.drain() if drain else []

    # the steps ---------------------------------------------------------------------------
    def command_for(self, t: float) -> np.ndarray:
        """The command (2,) acting over ``[t, t + Ts)``, ``t`` [s]; zeros before the first."""
        i = bisect_right(self.cmd_t, t + self.command_shift) - 1
        return self.cmd_u[i] if i >= 0 else np.zeros(2)

    def command_final(self, k: int, t: float) -> bool:
        """Whether the command acting over slot ``k`` (time ``t`` [s]) is known for good: a
        later one has come (they come in stamp order), or it waited ``command_wait`` slots.

        Without the wait a burst of samples (a reader thread, a process start) is stepped
        before the commands for them come in, with the command before: the replay of the
        recording, which has them all, then differs.
        """
        if self.cmd_t and self.cmd_t[-1] > t + self.command_shift:
            return True
        if not self.commands_come:
            return True
        if self.max_slot - k >= self.command_wait:
            self.counts.late_command += 1
            if not self.cmd_t:
                self.commands_come = False      # none at all: do not wait for them
            return True
        return False

    def drain(self) -> list[AlignedStep]:
        """The steps that can be taken now, in slot order (stops at the first slot that
        still waits for its command or its SVF output)."""
        steps: list[AlignedStep] = []
        while self.next_slot <= self.max_slot:
            k = self.next_slot
            z = self.samples.get(k)     # None: missing (a later sample, max_slot, is in)
            t = self.t0 + k * self.ts
            if not self.command_final(k, t):
                break                   # its command may still come
            svf = None
            if z is None:
                self.counts.missing_samples += 1
            else:
                if self.filter is not None:
                    svf = self.filter.step(k, z)
                else:
                    svf = self.svf.get(k)
                    if svf is None and self.max_slot - k < self.svf_wait:
                        break           # its SVF output may still come
                if svf is None:
                    self.counts.missing_svf += 1
            steps.append(AlignedStep(k, t, z, self.command_for(t), svf))
            self.samples.pop(k, None)
            self.svf.pop(k, None)
            self.next_slot += 1
        return steps
