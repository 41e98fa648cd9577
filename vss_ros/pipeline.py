"""The estimation pipeline over whole recordings: alignment, SVF, update-law inputs, EKF.

This is what ``vss replay`` runs; the live nodes run the same kernels sample by sample
(``svf.svf_step``, ``update_law.wall_torque_rate``, ``estimator.Estimator``) with the
same command rule (``command_index``) and the same sample grid.
"""
from __future__ import annotations

from dataclasses import dataclass
import math

from numba import njit
import numpy as np

from vss_ros.estimator import Estimator, EstimatorConfig, State, STATE_NAMES, Z95
from vss_ros.estimator.disruption import restart_slots
from vss_ros.rig import Rig
from vss_ros.svf import discretise, svf_segments, SvfConfig
from vss_ros.update_law import N_UL, wall_torque_rate


def command_shift(rig: Rig) -> float:
    """[s] added to a sample's time to find the command in effect over the interval it
    begins: a command acts ``command_delay`` after it was sent (the drives' lag,
    ``drive_time_constant``, the filter models: ``estimator.dynamics.drive``), and the one
    acting at the interval's middle is taken (with 1 ns for a command stamped on that
    instant). Live (``estimator_node``) and offline alike."""
    return 0.5 * rig.ts - rig.command_delay + 1e-9


def command_index(t_sample: np.ndarray, t_cmd: np.ndarray, rig: Rig) -> np.ndarray:
    """Index of the command in effect over [t(k), t(k+1)) for each sample (-1: none yet).

    (``command_shift``)
    """
    edge = np.asarray(t_sample) + command_shift(rig)
    return np.searchsorted(np.asarray(t_cmd), edge, side='right') - 1


@njit(cache=True)
def _ul_inputs(svf_out, phys, belt):
    n = svf_out.shape[0]
    UL = np.empty((n, N_UL))
    for k in range(n):
        UL[k] = wall_torque_rate(svf_out[k], phys, belt)
    return UL


def align_to_sensor_delay(t: np.ndarray, y: np.ndarray, u_t: np.ndarray, delay: float):
    """Delay the motor signals by the output encoder's lag, so all describe one instant.

    The estimate at t(k) then describes the rig at t(k) - delay (causal, as live).
    """
    y = y.copy()
    for j in (1, 2):
        ok = ~np.isnan(y[:, j])
        vals = np.interp(np.asarray(t) - delay, np.asarray(t)[ok], y[ok, j])
        y[:, j] = np.where(np.isnan(y[:, 0]), np.nan, vals)
    return y, np.asarray(u_t) + delay


def hold_missing(y: np.ndarray) -> np.ndarray:
    """Zero-order hold over NaN rows (what the SVF sees while samples are missing)."""
    out = y.copy()
    for k in range(1, out.shape[0]):
        bad = np.isnan(out[k])
        out[k, bad] = out[k - 1, bad]
    return out


@dataclass
class EstimateResult:
    """Estimator output over a recording: posterior at each sample time.

    t (n,) [s]; x (n, N_STATES) states (``STATE_NAMES``); var (n, N_STATES) variances; innov (n, 5)
    innovations (r, q1, q2, r_dot, Kvsa); contact (n,) bool; svf (n, 4, 3); wall_starts (n,)
    the count of wall (re)starts so far; repeats (n,) the earlier periods each sample's
    readings repeat bit for bit (``estimator.repeats``); torque_noise [Nm/sqrt(Hz)] the filter ran
    with at the end (``torque_noise`` or more, ``Estimator.torque_noise``); wall_rest_std [m]
    the wall place's width asked for (the rig file's unless set; 0: exact, tested);
    place_rejected [s] when the data rejected a place declared exact (None: never) and
    place_offset [m] the offset they showed then (learnt from there on); disruptions: the
    gaps longer than ``disruption_gap`` (``estimator.disruption``), disruption_ends [s]
    the samples that ended them.
    """

    t: np.ndarray
    x: np.ndarray
    var: np.ndarray
    innov: np.ndarray
    innov_var: np.ndarray
    contact: np.ndarray
    svf: np.ndarray
    cov_kw_dw: np.ndarray
    wall_starts: np.ndarray
    repeats: np.ndarray
    torque_noise: float = math.nan
    wall_rest_std: float = math.nan
    place_rejected: float | None = None
    place_offset: float = math.nan
    disruptions: int = 0
    disruption_ends: np.ndarray | None = None

    def restarts(self) -> np.ndarray:
        """Times [s] at which the wall was learnt afresh: a contact found in the data, a
        change detected in contact."""
        s = np.nan_to_num(self.wall_starts, nan=0.0)
        return self.t[np.flatnonzero(np.diff(s, prepend=0.0) > 0)]

    @property
    def kw(self) -> np.ndarray:
        return self.x[:, State.KW]

    @property
    def dw(self) -> np.ndarray:
        return self.x[:, State.DW]

    def final(self, name: str) -> tuple[float, float, float]:
        """(estimate, 95 % low, 95 % high) of a state at the last sample."""
        i = STATE_NAMES.index(name)
        v, sd = self.x[-1, i], math.sqrt(max(self.var[-1, i], 0.0))
        return float(v), float(v - Z95 * sd), float(v + Z95 * sd)

    def repeating_since(self) -> float | None:
        """The time [s] from which the readings repeat earlier periods bit for bit up to the
        end (None: the last sample is no repeat)."""
        if not self.repeats[-1] > 0.0:
            return None
        fresh = np.flatnonzero(~(self.repeats > 0.0))
        return float(self.t[fresh[-1] + 1 if fresh.size else 0])

    def first_contact(self) -> float | None:
        idx = np.flatnonzero(self.contact)
        return float(self.t[idx[0]]) if idx.size else None


def estimate(rig: Rig, t: np.ndarray, y: np.ndarray, u_t: np.ndarray, u: np.ndarray,
             config: EstimatorConfig | None = None, svf: SvfConfig | None = None,
             svf_states: np.ndarray | None = None) -> EstimateResult:
    """Run SVF + EKF + update law over a recording.

    Parameters
    ----------
    t : (n,) sample stamps [s], uniformly spaced at the rig rate (NaN rows in ``y`` are
        missing samples: predict only).
    y : (n, 3) encoder readings [r (rad), q1 (m), q2 (rad)].
    u_t, u : command stamps [s] and setpoints (m, 2) [m/s, rad/s] as sent.
    svf_states : optional (n, 4, 3) SVF output as recorded live (else recomputed, restarted
        after each gap longer than ``config.disruption_gap``, as the live estimator's).
    """
    config = config or EstimatorConfig()
    svf = svf or SvfConfig()
    y = np.asarray(y, dtype=np.float64)
    if config.sensor_delay > 0.0:
        y, u_t = align_to_sensor_delay(t, y, u_t, config.sensor_delay)
    missing = np.isnan(y).any(axis=1)
    ends = restart_slots(missing, config.disruption_gap, rig.ts)
    if svf_states is None:
        Ad, Bd = discretise(svf.wn, svf.a, rig.ts)
        svf_states = svf_segments(Ad, Bd, np.ascontiguousarray(hold_missing(y)), ends)
    ci = command_index(t, u_t, rig)
    U = np.where(ci[:, None] >= 0, np.asarray(u)[np.clip(ci, 0, None)], 0.0)
    phys = rig.physics_array()
    UL = _ul_inputs(svf_states, phys, config.belt_anticipation)
    UL[missing] = np.nan
    Z = np.column_stack([y, svf_states[:, 1, 0]])
    Z[missing] = np.nan
    first = int(np.flatnonzero(~missing)[0])
    est = Estimator(rig, config, svf)
    b = est.run(Z[first:], U[first:], UL[first:])

    def _pad(a):        # the samples before the first reading: none
        return np.concatenate([np.full((first,) + a.shape[1:], np.nan), a]) if first else a
    return EstimateResult(t=np.asarray(t), x=_pad(b.x), var=_pad(b.var),
                          innov=_pad(b.innov), innov_var=_pad(b.innov_var),
                          contact=_pad(b.contact) > 0.5, svf=svf_states,
                          cov_kw_dw=_pad(b.cov_kw_dw), wall_starts=_pad(b.starts),
                          torque_noise=est.torque_noise, repeats=_pad(b.repeats),
                          wall_rest_std=est.given.wall_rest_std,
                          place_rejected=(float(t[first + est.place_rejected_at])
                                          if est.place_rejected else None),
                          place_offset=est.place_offset, disruptions=est.disruptions,
                          disruption_ends=np.asarray(t)[ends])
