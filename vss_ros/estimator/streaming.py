"""The estimator's Python face: ``Estimator`` holds the kernels' arrays and steps them,
sample by sample (the live node) or over a whole recording (the offline replay)."""
from __future__ import annotations

from dataclasses import dataclass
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
from vss_ros.estimator.layout import Mem, N_STATES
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
    """

    def __init__(self, rig: Rig, config: EstimatorConfig | None = None,
                 svf: SvfConfig | None = None) -> None:
        self.rig = rig
        self.phys = rig.physics_array()
        self.configure(config or EstimatorConfig(), svf or SvfConfig())
        self.reset()

    def configure(self, config: EstimatorConfig, svf: SvfConfig | None = None) -> None:
        """Apply new tuning (``svf``: the filter behind the update-law inputs; None: as
        before); state and covariance carry over."""
        self.config = config
        self.svf = svf or self.svf
        self.cfg = kernel_config(self.rig, config, self.svf)
        self.qc = process_noise(config, self.rig)

    def reset(self) -> None:
        """Forget everything: the next sample initialises the state (Kw = kw0 again)."""
        self.x: np.ndarray | None = None
        self.P: np.ndarray | None = None
        self.mem = new_memory(found=self.config.wall_rest_std == 0.0)
        self.buf = new_history(self.rig)
        self.rec = new_record(self.rig)
        self.y = np.full(5, np.nan)
        self.s = np.full(5, np.nan)
        self.samples = 0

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
        self._start(z)
        x, P = np.empty(N_STATES), np.empty((N_STATES, N_STATES))
        ekf_step(self.x, self.P, z, np.asarray(u, dtype=np.float64),
                 np.asarray(ul, dtype=np.float64), self.cfg, self.phys, self.qc, self.mem,
                 self.buf, self.rec, self.y, self.s, x, P)
        self.samples += 1
        return x, P

    def run(self, z: np.ndarray, u: np.ndarray, ul: np.ndarray) -> Batch:
        """Step over whole arrays in one compiled loop (``step.run_batch``): ``z`` (n, 4)
        measurements at t(k) (NaN rows: missing, predict only), ``u`` (n, 2) commands in
        effect from t(k) to t(k+1), ``ul`` (n, N_UL) update-law inputs. Starts from the
        first row when nothing was stepped yet; the state carries on afterwards."""
        z = np.ascontiguousarray(z, dtype=np.float64)
        self._start(z[0])
        out = run_batch(self.x, self.P, z, np.ascontiguousarray(u, dtype=np.float64),
                        np.ascontiguousarray(ul, dtype=np.float64), self.cfg, self.phys,
                        self.qc, self.mem, self.buf, self.rec, self.y, self.s)
        self.samples += z.shape[0]
        return Batch(*out)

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
