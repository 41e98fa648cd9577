"""The estimator's Python face: ``Estimator`` holds the kernels' arrays and steps them,
sample by sample (the live node) or over a whole recording (the offline replay)."""
from __future__ import annotations

from dataclasses import dataclass, fields
import math

import numpy as np

from vss_ros.estimator.config import (
    EstimatorConfig,
    initial_state,
    kernel_config,
    new_history,
    new_memory,
    new_record,
    process_noise,
    torque_noise_in_use,
)
from vss_ros.estimator.disruption import (
    gap_slots,
    restart_kinematics,
    settle_samples,
)
from vss_ros.estimator.layout import Mem, N_STATES, State
from vss_ros.estimator.place_test import learner_config, PlaceTest, widened
from vss_ros.estimator.repeats import last_repeats
from vss_ros.estimator.step import ekf_step, run_batch
from vss_ros.rig import Rig
from vss_ros.svf import SvfConfig


@dataclass
class Batch:
    """The posterior at each sample of a ``run`` (n samples): ``x`` (n, N_STATES) states
    (``STATE_NAMES``), ``var`` (n, N_STATES) their variances, ``innov``, ``innov_var``
    (n, 5) innovations (r, q1, q2, r_dot, Kvsa) and their variances, ``cov_kw_dw`` (n,) the
    Kw/Dw covariance, ``contact`` (n,) 1 in contact at the prior, ``starts`` (n,) walls
    learnt afresh so far, ``repeats`` (n,) the earlier periods each sample's readings
    repeat bit for bit."""

    x: np.ndarray
    var: np.ndarray
    innov: np.ndarray
    innov_var: np.ndarray
    cov_kw_dw: np.ndarray
    contact: np.ndarray
    starts: np.ndarray
    repeats: np.ndarray


class Estimator:
    """The estimator: one sample at a time (``step``, the live node) or a whole recording
    at once (``run``, the offline replay), with the same kernels.

    ``step(z, u, ul)`` takes the measurements at t(k), returns the posterior at t(k), and
    predicts to t(k+1) with command ``u`` and update-law inputs ``ul``.

    The rig file's wall place taken as exact (``wall_rest_std`` 0) is tested on the data by
    a second estimator that learns it within the rig file's ``wall_rest_std``
    (``place_test``); while on trial Kw's and Dw's variances are widened by the two
    estimators' disagreement beyond what a right place explains (``place_test.widened``);
    once the data reject it (``place_rejected``, ``place_offset``) the learner's estimate is
    given out from the rejecting sample on.

    A gap in the samples longer than ``disruption_gap`` is a disruption
    (``estimator.disruption``): the kinematic states restart from the sample after it, the
    wall is kept, and the SVF readings and update-law inputs are not taken for
    ``settle_samples`` (``disruptions`` counts them, ``settling`` says one is recent). The
    caller restarts its SVF on that sample (``svf.GridSvf.restart_after``, the pipeline's
    ``restart_slots``).
    """

    def __init__(self, rig: Rig, config: EstimatorConfig | None = None,
                 svf: SvfConfig | None = None) -> None:
        self.rig = rig
        self.phys = rig.physics_array()
        self.x: np.ndarray | None = None
        self.learner: Estimator | None = None
        self.place_rejected_at: int | None = None
        self.place_offset = math.nan
        self.configure(config or EstimatorConfig(), svf or SvfConfig())
        self.reset()

    def configure(self, config: EstimatorConfig, svf: SvfConfig | None = None) -> None:
        """Apply new tuning (``svf``: the filter behind the update-law inputs; None: as
        before); state and covariance carry over. A place the data rejected stays learnt."""
        self.given = config
        if config.wall_rest_std == 0.0 and self.place_rejected:
            config = learner_config(config, self.rig)
        self.config = config
        self.svf = svf or self.svf
        self.cfg = kernel_config(self.rig, config, self.svf)
        self.qc = process_noise(config, self.rig)
        if config.wall_rest_std > 0.0:
            self.learner = None
            return
        learn = learner_config(config, self.rig)
        if self.learner is not None:
            self.learner.configure(learn, self.svf)
            return
        self.learner = Estimator(self.rig, learn, self.svf)
        self.place_test = PlaceTest(self.rig)
        if self.initialised:            # set to exact live: the learner goes on from here
            lr = self.learner
            lr.x, lr.P = self.x.copy(), self.P.copy()
            i = State.WALL_REST
            lr.P[i, i] = max(lr.P[i, i], learn.wall_rest_std ** 2)
            lr.mem, lr.buf, lr.rec = self.mem.copy(), self.buf.copy(), self.rec.copy()
            lr.gap, lr.settle = self.gap, self.settle

    def reset(self) -> None:
        """Forget everything: the next sample initialises the state (Kw = kw0 again)."""
        self.x: np.ndarray | None = None
        self.P: np.ndarray | None = None
        if self.place_rejected:       # the exact place is on trial again
            self.place_rejected_at, self.place_offset = None, math.nan
            self.configure(self.given, self.svf)
        if self.learner is not None:
            self.learner.reset()
            self.place_test = PlaceTest(self.rig)
        self.mem = new_memory(found=self.config.wall_rest_std == 0.0)
        self.buf = new_history(self.rig)
        self.rec = new_record(self.rig)
        self.y = np.full(5, np.nan)
        self.s = np.full(5, np.nan)
        self.samples = 0
        self.gap = 0                # sample periods since the last reading
        self.settle = 0             # samples still to come without SVF readings
        self.disruptions = 0
        self.last_gap = math.nan    # [s] the last disruption's gap

    @property
    def settling(self) -> bool:
        """A disruption's restart is recent: the SVF readings are not yet taken."""
        return self.settle > 0

    def _disrupted(self, present: bool) -> bool:
        """Count a sample (``present``: with a reading); True when it ends a disruption."""
        self.gap += 1
        if not present:
            return False
        hit = self.initialised and self.gap > gap_slots(self.config.disruption_gap,
                                                        self.rig.ts)
        if hit:
            self.last_gap = self.gap * self.rig.ts
        self.gap = 0
        return hit

    def _restart(self, z: np.ndarray) -> None:
        """A disruption ended at the reading ``z``: the kinematic states from it."""
        x0, P0 = initial_state(z, self.rig, self.config)
        restart_kinematics(self.x, self.P, self.mem, x0, P0, self.phys)
        self.settle = settle_samples(self.svf, self.rig.ts)
        self.disruptions += 1

    def _settling(self, z: np.ndarray, ul: np.ndarray, n: int) -> tuple[np.ndarray, np.ndarray]:
        """``z`` (n, 4), ``ul`` (n, N_UL) without the SVF's readings over the first
        ``settle`` rows (copies when changed)."""
        m = min(self.settle, n)
        if m == 0:
            return z, ul
        z, ul = z.copy(), ul.copy()
        z[:m, 3] = np.nan
        ul[:m] = np.nan
        self.settle -= m
        return z, ul

    @property
    def place_rejected(self) -> bool:
        """The data rejected the place declared exact (the learner's estimate is given)."""
        return self.place_rejected_at is not None

    def _adopt_learner(self, sample: int) -> None:
        """The data rejected the exact place at ``sample``: go on as the learner."""
        lr = self.learner
        self.place_rejected_at = sample
        self.place_offset = self.place_test.offset
        self.x, self.P, self.mem, self.buf, self.rec = lr.x, lr.P, lr.mem, lr.buf, lr.rec
        self.y, self.s = lr.y, lr.s
        self.gap, self.settle = lr.gap, lr.settle
        self.config, self.cfg, self.qc = lr.config, lr.cfg, lr.qc
        self.learner = None

    @property
    def initialised(self) -> bool:
        return self.x is not None

    def _start(self, z: np.ndarray) -> None:
        """The state from the first sample ``z`` unless one is running."""
        if self.x is None:
            if np.isnan(z[:3]).any():
                raise ValueError('the first sample must contain r, q1 and q2')
            self.x, self.P = initial_state(z, self.rig, self.config)

    def step(self, z: np.ndarray, u: np.ndarray, ul: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """One sample. ``z = [r, q1, q2, r_dot_svf]`` (NaN: missing) -> (x, P) at t(k)."""
        z = np.asarray(z, dtype=np.float64)
        ul = np.asarray(ul, dtype=np.float64)
        if self._disrupted(not np.isnan(z[0])):
            self._restart(z)
        self._start(z)
        zz, uu = self._settling(z[None, :], ul[None, :], 1)
        x, P = np.empty(N_STATES), np.empty((N_STATES, N_STATES))
        ekf_step(self.x, self.P, zz[0], np.asarray(u, dtype=np.float64), uu[0], self.cfg,
                 self.phys, self.qc, self.mem, self.buf, self.rec, self.y, self.s, x, P)
        self.samples += 1
        if self.learner is not None:
            touching = self.learner.contact        # at the prior, as ``run`` has it
            xl, Pl = self.learner.step(z, u, ul)
            k = State.KW
            starts = self.learner.mem[Mem.STARTS]
            if self.place_test.feed(x[k], P[k, k], xl[k], Pl[k, k], xl[State.WALL_REST],
                                    touching, starts) is not None:
                self._adopt_learner(self.samples - 1)
                return xl, Pl
            for i in (State.KW, State.DW):
                P[i, i] = widened(x[i], P[i, i], xl[i], Pl[i, i])[0]
        return x, P

    def run(self, z: np.ndarray, u: np.ndarray, ul: np.ndarray) -> Batch:
        """Step over whole arrays in one compiled loop (``step.run_batch``) between
        disruptions: ``z`` (n, 4) measurements at t(k) (NaN rows: missing, predict only),
        ``u`` (n, 2) commands in effect from t(k) to t(k+1), ``ul`` (n, N_UL) update-law
        inputs. Starts from the first row when nothing was stepped yet; the state carries on
        afterwards. Equal to ``step`` row by row."""
        z = np.ascontiguousarray(z, dtype=np.float64)
        u = np.ascontiguousarray(u, dtype=np.float64)
        ul = np.ascontiguousarray(ul, dtype=np.float64)
        n = z.shape[0]
        have = np.flatnonzero(~np.isnan(z[:, 0]))
        # the rows that end a disruption, as ``step`` finds them (``_disrupted``)
        since = np.diff(have, prepend=-self.gap - 1) if have.size else have
        ends = have[since > gap_slots(self.config.disruption_gap, self.rig.ts)]
        cuts = [int(k) for k in ends if self.initialised or k > have[0]]
        edges = [0, *[k for k in cuts if k > 0], n]
        parts = []
        for a, b in zip(edges, edges[1:]):
            if a in cuts:
                self.last_gap = float(since[have == a][0]) * self.rig.ts
                self._restart(z[a])
            parts.append(self._run_part(z[a:b], u[a:b], ul[a:b]))
        self.gap = n - int(have[-1]) - 1 if have.size else self.gap + n
        if len(parts) == 1:
            return parts[0]
        return Batch(*(np.concatenate([getattr(p, f.name) for p in parts])
                       for f in fields(Batch)))

    def _run_part(self, z: np.ndarray, u: np.ndarray, ul: np.ndarray) -> Batch:
        """``run`` over rows with no disruption after the first."""
        z, ul = self._settling(z, ul, z.shape[0])
        self._start(z[0])
        out = run_batch(self.x, self.P, z, np.ascontiguousarray(u, dtype=np.float64),
                        np.ascontiguousarray(ul, dtype=np.float64), self.cfg, self.phys,
                        self.qc, self.mem, self.buf, self.rec, self.y, self.s)
        first = self.samples
        self.samples += z.shape[0]
        b = Batch(*out)
        if self.learner is not None:
            bl = self.learner.run(z, u, ul)
            i = State.KW
            k = self.place_test.feed(b.x[:, i], b.var[:, i], bl.x[:, i], bl.var[:, i],
                                     bl.x[:, State.WALL_REST], bl.contact,
                                     bl.starts)
            trial = slice(0, b.var.shape[0] if k is None else k)
            for j in (State.KW, State.DW):
                b.var[trial, j] = widened(b.x[trial, j], b.var[trial, j], bl.x[trial, j],
                                          bl.var[trial, j])
            if k is not None:
                for f in fields(Batch):
                    getattr(b, f.name)[k:] = getattr(bl, f.name)[k:]
                self._adopt_learner(first + k)
        return b

    def predict(self, u: np.ndarray, ul: np.ndarray) -> None:
        """Predict only (a missing sample: recorded as one, as the replay does)."""
        self.step(np.full(4, np.nan), u, ul)
        self.samples -= 1

    @property
    def contact(self) -> bool:
        return bool(self.mem[Mem.CONTACT])

    @property
    def wall_starts(self) -> int:
        """Walls learnt afresh so far: contacts found in the data and changes detected."""
        return int(self.mem[Mem.STARTS])

    @property
    def wall_changes(self) -> int:
        """Wall changes detected in contact so far."""
        return int(self.mem[Mem.CHANGES])

    @property
    def periods_repeated(self) -> int:
        """The earlier periods the last sample's readings repeat bit for bit (``repeats``:
        the wall's interval counts them once)."""
        return int(last_repeats(self.mem, self.rec))

    @property
    def torque_noise(self) -> float:
        """The torque noise in use [Nm/sqrt(Hz)] (``torque_noise_in_use``)."""
        return torque_noise_in_use(self.config, self.mem)

    @property
    def nis_mean(self) -> float:
        """Mean normalised innovation squared per scalar measurement (1 when consistent)."""
        return self.mem[Mem.NIS_SUM] / self.mem[Mem.NIS_N] if self.mem[Mem.NIS_N] else math.nan
