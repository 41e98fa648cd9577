"""Extended Kalman filter with the update law (SPEC 2.2, 2.3): 9 states.

``x = [r, r_dot, q1, q2, Kvsa, Kw, Dw, xw0, q1_error]`` (rad, rad/s, m, rad, Nm/rad, N/m,
N s/m, m, m),
inputs ``u = [u1, u2]`` (m/s, rad/s), sample time ``Ts``.

Order of operations at sample k (the timing pitfall of SPEC 2.2): the prior for t(k) is
corrected with the measurements taken at t(k) (``update``), the posterior is the estimate
stamped t(k), then it is predicted to t(k+1) (``predict``) with the command in effect over
that interval.

Pure kernels ``ekf_update`` / ``ekf_predict`` work in place on arrays and are compiled with
numba; the live node steps them one sample at a time through ``Estimator`` and the offline
replay runs them in a compiled loop (``run_batch``): the same code in both.

Deviations from the report, each measured in ``benchmarks/accuracy.py``:
- the output dynamics are integrated with ``n_substeps`` Stoermer-Verlet sub-steps, the
  damping split trapezoidally (the report's single forward-Euler step adds negative
  damping at the 33 Hz output resonance, which the filter then books as wall damping; a
  first-order step puts the damping force off the position's, which a brisk motion
  against a stiff damper reads as stiffness). In contact with a stiff damper it takes
  more (``SUBSTEP_DAMPING``). The motors follow their (delayed) setpoints with the rig's
  first-order drive lag (``_drive``).
- the measurement noise of the output encoder is inflated by the number of samples one
  quantisation error persists, ``step / (|r_dot| Ts)`` (quantisation is not white noise
  when the output moves less than a step per sample), so the covariance stays honest.
- the pivot encoder's quantisation error is one error while the pivot is parked, not white
  noise: ``q1_error`` is a considered state (Schmidt: its variance carried, its mean held at
  zero, ``_q1_cell``), so Kvsa's reading and with it Kw and Dw keep the scale uncertainty
  a parked pivot leaves them.
- readings that repeat earlier periods bit for bit (a rig quieter than an encoder step on a
  motion periodic in whole samples: a simulation) hold the same errors again: the interval
  given out for the wall counts the copies once (``_repeats``, ``_repeated_wall``).
- the torque noise is the least the rig has: raised where the output innovations say it is
  more (``_learn_torque_noise``), so a rig with more unmodelled torque than assumed does
  not read it as a changing wall.
- out of contact Kw and Dw are frozen (zero gain, zero process noise): they are not
  observable there, so they hold instead of drifting.
- the wall is not the rig file's (SPEC 1.3): its rest position ``xw0`` is a state whose
  prior is the rig file's value with the width ``wall_rest_std`` (found in the data at each
  contact: ``_watch_contact``, ``ekf_step``; a fitted place learnt once Kw is known to a
  third, ``PLACE_HOLD_Z``); the wall force is clipped at zero (the string
  cannot push) in the dynamics and the Jacobians; Kw, Dw are learnt afresh when the wall
  torque's residual says the wall changed (``_watch_change``) or a wall gone has not been
  seen for a while (``_watch_absence``), and forget (a fading factor on their covariance,
  as in a strong tracking filter) while the output innovations say the wall model is
  wrong.
"""
from __future__ import annotations

from dataclasses import dataclass, fields, replace
import math

from numba import njit
import numpy as np

from vss_ros.model import (
    d2k0_dq1,
    dk0_dq1,
    P_DVSA,
    P_J,
    P_K,
    P_KB,
    P_L,
    P_LEVER,
    spring_deflection,
    spring_torque_exact,
    zero_deflection_stiffness,
)
from vss_ros.rig import Rig
from vss_ros.svf import group_delay, SvfConfig
from vss_ros.update_law import N_UL

N_STATES = 9
STATE_NAMES = ('r', 'r_dot', 'q1', 'q2', 'kvsa', 'kw', 'dw', 'wall_rest', 'q1_error')
IR, IRD, IQ1, IQ2, IK, IKW, IDW, IXW, IQE = range(N_STATES)
WALL_STATES = (IKW, IDW, IXW)

# kernel configuration vector
(C_TS, C_NSUB, C_BELT, C_ALPHA_K, C_ALPHA_D, C_RSTEP, C_Q1STEP, C_Q2STEP, C_QUANT,
 C_QUANT_MAX, C_R_RDOT, C_USE_KVSA, C_TAU, C_ALPHA_BOOST, C_Q_BOOST, C_KVSA_FLOOR,
 C_IV, C_PLAY, C_FRICTION, C_RB, C_LIMIT, C_KSTOP, C_EXPONENT, C_XW_STD, C_DET_K, C_DET_MIN,
 C_RELEARN, C_KW0_STD, C_DW0_STD, C_XW_PRIOR, C_UNILATERAL, C_SVF_DELAY, C_CHG_Z,
 C_CHG_T, C_CHG_WARM, C_CHG_FLOOR, C_KW0, C_DW0, C_FADE_NIS, C_FADE_T, C_DRIVE_DECAY,
 C_DRIVE_TAU, C_TN_LEARN, C_REP_EVERY) = range(44)
N_CFG = 44
# aux vector: time in contact [s], NIS sum, NIS count, contact flag of last predict, wall
# found (contact detected in the data), free-motion mean square of the wall torque [Nm^2],
# free samples seen, samples above the threshold in a row, time out of contact [s], ring
# buffer head and fill, contacts detected so far; change detector: residual variance
# [Nm^2], samples behind it, signed run length, changes detected; a contact found this step
# (> 0: re-run the window) or a change (< 0: samples to re-run), the sample record's head and
# fill; the output innovations' moving NIS (fading), the time [s] the wall has not been seen
# in contact (< 0: gone, out of the model until seen again), the log variance factor of this
# fading episode (< 0: counted as a change, minus the quiet time [s] before the next may
# count), samples in a row a gone wall's torque was seen; the Kw [N/m] and Dw [N s/m] of the
# contact detector's hinge fit; the drives' velocities [m/s, rad/s] (``_drive``) and
# whether they are set; the free-motion wall torque's negative samples and their mean square;
# the pivot position [m] the pivot encoder's error ``q1_error`` belongs to (``_q1_cell``;
# NaN: none drawn yet); 1 while the wall place is the prior's (no kink at the contact:
# learnt from the first sample, not held till Kw is known); the samples since this fading
# episode began; 1 while the wall is one learnt afresh from kw0, dw0 (``_restart_wall``);
# the log of the factor on the torque noise's variance learnt from the innovations
# (``_learn_torque_noise``); the change detector's averages over the last CHANGE_WINDOW s
# in contact: of the samples' independent shares, of the residual [Nm] and of the wall
# torque [Nm] so weighted, and of the estimate's share of its variance [Nm^2], and the
# samples in a row that average was beyond its bound (``_mean_residual_z``); the deepest the
# lever went into this wall [m] since it was learnt afresh (``_watch_absence``); the samples
# stepped, the one the last found contact's re-run began at, that contact's second pass
# (``_relinearise``: -1 none, 0 waiting for Kw to be known, 1 due) and the place's variance
# [m^2] and its ``A_XWFREE`` at the contact; the samples in a row the averaged residual was
# beyond CHANGE_Z_WIDEN of its sd, the time [s] in contact it was within it before, and
# that quiet time when the excursion began (``_hold_implied_kw``); the period [samples] the
# readings repeat exactly with (0: none found) and the samples since it was last searched
# for (``_repeats``)
(A_TC, A_NIS, A_NNIS, A_CONTACT, A_FOUND, A_MS, A_NFREE, A_ABOVE, A_OUT, A_HEAD, A_NBUF,
 A_CONTACTS, A_EVAR, A_NE, A_RUN, A_CHANGES, A_REWIND, A_HHEAD, A_HFILL,
 A_FNIS, A_ABSENT, A_FADED, A_SEEN, A_HKW, A_HDW, A_V1, A_V2, A_VSET, A_NNEG,
 A_MSN, A_Q1CELL, A_XWFREE, A_FADEN, A_RELEARNT, A_LTN, A_CW, A_CM, A_CQ, A_CT,
 A_CRUN, A_DMAX, A_NSAMP, A_CSAMP, A_PASS, A_PXW, A_KINKLESS, A_WIDE, A_QUIET,
 A_QBEFORE, A_PERIOD, A_PSEARCH) = range(51)
N_AUX = 51
DETECT_WINDOW = 0.5     # [s] of (r, T_w) history the contact detector fits its hinge to
FADE_CHANGE = math.log(100.0)  # a fading episode widening Kw's variance this much: a change
SUBSTEP_DAMPING = 0.15  # largest h (Dvsa + Dw L^2) / J of a sub-step in contact
MAX_SUBSTEPS = 64       # ... reached with at most this many sub-steps
CHANGE_CANDIDATES = 32   # most change points tried when a change is detected
FADE_MAX = 4.0          # largest fading factor (variance multiplier) of one step
CHANGE_HOLD = 0.75      # a change test's run goes on while beyond this share of its bound
CHANGE_WINDOW = 1.0     # [s] in contact the change test's residual is also averaged over
CHANGE_Z_MEAN = 4.0     # ... a change when that average is beyond this many of its sd
CHANGE_Z_WIDEN = 2.0    # ... Kw's interval held to the Kw it implies beyond this many
CHANGE_WIDEN_MIN = 0.05  # ... and beyond this share of the wall torque
QUIET_BEFORE = 2.0      # ... after it was within CHANGE_Z_WIDEN for this long [s] in contact
Z95 = 1.959963984540054  # two-sided 95 % quantile of the normal distribution
FADE_GATE = 0.5         # [s] in contact a wall re-learnt at a change is not faded for (_fade)
FADE_GAP = 0.25         # [s] time constant a fading episode's widening is forgotten with
DETECT_SAMPLES = 4      # samples above the threshold in a row that make a contact
FRESH_RATE_STD = 0.5    # [rad/s] the lever's rate at a fresh start (and a wall's restart)
# The wall's place is learnt only once Kw is known to a third (its sd below Kw / 3): the
# place acts on the force through Kw (d force / d xw0 = -Kw), and a linearisation about a
# Kw that is still +-3000 N/m moved the place on the noise. In the first 0.3 s after a
# contact was found the filter took the wall 1.4 mm far at 12 and 14 bit (Dw 29 for 2), and
# 0.8 mm at 10 bit, where the slow information kept a third of it at 60 s (the 10-bit
# offsets' Kw +0.80 +- 0.61 %); with the place held +0.25 and +0.11 mm at 12 and 14 bit,
# +0.31 mm at 10 bit, Kw +0.11 +- 0.62 % (benchmarks/first_contact.py). With an exact
# reading the place does not move in that time either (24 bit: the fit's -0.5 mm stays).
# Not a place the detector could not fit (no kink in its window: the prior's place, 10 mm
# wide): held, Kw never got to a third (an 11-bit wall 5 mm off: 369 +- 216 N/m at 60 s),
# so that one is learnt from the first sample (``A_XWFREE``), as before the hold.
PLACE_HOLD_Z = 3.0
# ``_pair_update``'s gain masks: the place's alone; all three wall states'
FREEZE_PLACE, FREEZE_WALL = 1, 2
RELIN_AFTER = 1.0       # [s] a found contact's Kw took to be known before its second pass
RELIN_SPAN = 10.0       # [s] of samples recorded for it (a contact longer ago: no second pass)
XW_WALK_TIME = 1.0      # [s] in contact over which the wall place's random walk decays
TN_NIS_CLIP = 4.0       # ``_learn_torque_noise``: the NIS of one sample counted at most
TN_MAX = math.log(1e4)  # ... and the torque noise's variance raised at most 1e4 times
QUANT_CAP_RATE = 200.0  # [Hz] ``quantisation_max_inflation`` counts samples of this rate
REPEAT_WINDOW = 16      # samples in a row whose readings must repeat for a period to be found
REPEAT_SEARCH = 0.25    # [s] between searches for it


class ConfigError(ValueError):
    """An estimator setting out of its range."""


@dataclass(frozen=True)
class EstimatorConfig:
    """Tuning of the estimator; every value is live-tunable in the estimator node.

    Noise values are standard deviations of continuous white noise (per sqrt(s)).
    """

    belt_anticipation: bool = True
    alpha_k: float = 0.0            # update-law gain for Kw [1/(Nm s^2)]; 0 disables
    alpha_d: float = 0.0            # update-law gain for Dw; 0 disables
    ul_instrument: bool = True      # instrumental-variable update law (see ekf_predict)
    n_substeps: int = 8             # Stoermer-Verlet sub-steps per sample of the output
    torque_noise: float = 0.002     # unmodelled torque on the output [Nm/sqrt(Hz)]
    q_velocity_noise: float = 2e-3  # q1 [m/s / sqrt(Hz)] and q2 [rad/s/sqrt(Hz)] drive error
    kvsa_noise: float = 5.0         # Kvsa random walk [Nm/rad/sqrt(s)]
    kw_noise: float = 0.5           # Kw random walk [N/m/sqrt(s)]
    dw_noise: float = 0.05          # Dw random walk [N s/m/sqrt(s)]
    svf_velocity_noise: float = math.inf  # std of the SVF r_dot measurement [rad/s]; inf: unused
    use_kvsa_measurement: bool = True
    quantisation_aware: bool = True
    quantisation_max_inflation: float = 200.0  # its cap, in samples at 200 Hz (a time: 1 s)
    schedule_tau: float = 2.0       # [s] in contact over which boosts decay to 1
    alpha_boost: float = 1.0        # alpha multiplier at first contact
    q_boost: float = 100.0          # Kw/Dw process-noise multiplier at first contact
    # extended model (vss analyze): the effects the estimator can learn; defaults: nominal
    backlash_width: float = 0.0         # backlash between motor 2 and the lever [rad]
    coulomb_friction_torque: float = 0.0    # dry friction at the output [Nm]
    belt_damping: float = 0.0       # Rb parallel to the belt [Nms/rad]
    spring_saturation_limit: float = math.inf  # spring bottoms out beyond this deflection [rad]
    spring_saturation_stop_stiffness: float = 5000.0  # bottomed-out spring [Nm/rad]
    hunt_crossley_exponent: float = 1.0      # Hunt-Crossley exponent (1: Kelvin-Voigt)
    sensor_delay: float = 0.0       # output-encoder lag [s]: the motor signals are aligned to it
    kw0: float = 0.0                # initial Kw [N/m] (no prior knowledge: 0)
    dw0: float = 0.0                # initial Dw [N s/m]
    kw0_std: float = 3000.0         # initial Kw standard deviation [N/m]
    dw0_std: float = 50.0           # initial Dw standard deviation [N s/m]
    wall_rest_std: float = 0.0      # std [m] of the rig file's wall_rest (the prior of xw0);
                                    # 0: the rig file's wall is exact, as in the report
    wall_rest_noise: float = 1e-3   # xw0 random walk [m/sqrt(s)] just after a contact was
                                    # found, decaying as the boosts do (schedule_tau): the
                                    # wall stays put, its first samples' errors do not
    contact_threshold: float = 6.0  # contact: wall torque above this many free-motion RMS
                                    # (on top of a frozen quantisation error's bound)
    contact_torque_min: float = 0.05  # ... and above this [Nm]
    relearn_after: float = 0.5      # [s] out of contact after which the contact detector
                                    # watches for a wall nearer than the known one; no wall
                                    # seen in contact for this long: the wall is gone
    unilateral_wall: bool = True    # the wall force is clipped at zero (a string can't push)
    change_threshold: float = 4.0   # wall change: torque residual beyond this many RMS ...
    change_floor: float = 0.003     # ... (an RMS of at least this share of the wall torque)
    change_time: float = 0.15       # ... on one side for this long [s]; 0: never
    change_warmup: float = 2.0      # [s] in contact after a (re)start before it learns the RMS
    fading_nis: float = 3.0         # fading: the output innovations' mean NIS above this ...
    fading_time: float = 0.05       # ... over this time constant [s] widens Kw, Dw; 0: never
    torque_noise_learn_time: float = 1.0  # [s]: torque_noise raised where the output
                                    # innovations say it is more (``_learn_torque_noise``);
                                    # 0: torque_noise as given

    def __post_init__(self) -> None:
        for f in fields(self):
            v = getattr(self, f.name)
            if isinstance(v, bool) or f.name in ('belt_anticipation', 'use_kvsa_measurement',
                                                  'quantisation_aware', 'ul_instrument',
                                                  'unilateral_wall'):
                if not isinstance(v, bool):
                    raise ConfigError(f'{f.name} must be true or false, got {v!r}')
                continue
            if not isinstance(v, (int, float)) or math.isnan(v):
                raise ConfigError(f'{f.name} must be a number, got {v!r}')
            if f.name == 'spring_saturation_limit':
                if v <= 0.0:
                    raise ConfigError(f'spring_saturation_limit must be > 0 (inf: none), got {v}')
                continue
            if f.name == 'svf_velocity_noise':
                if v <= 0.0:
                    raise ConfigError('svf_velocity_noise must be > 0 (inf disables it), '
                                      f'got {v}')
                continue
            if math.isinf(v):
                raise ConfigError(f'{f.name} must be finite, got {v}')
            if f.name in ('kw0', 'dw0'):
                continue
            if v < 0.0:
                raise ConfigError(f'{f.name} must be >= 0, got {v}')
        if int(self.n_substeps) != self.n_substeps or not 1 <= self.n_substeps <= 64:
            raise ConfigError(f'n_substeps must be an integer 1..64, got {self.n_substeps}')
        if self.schedule_tau <= 0.0:
            raise ConfigError(f'schedule_tau must be > 0 s, got {self.schedule_tau}')
        if self.alpha_boost < 1.0 or self.q_boost < 1.0:
            raise ConfigError('alpha_boost and q_boost must be >= 1 (they decay to 1)')
        if self.quantisation_max_inflation < 1.0:
            raise ConfigError('quantisation_max_inflation must be >= 1')
        if self.kw0_std <= 0.0 or self.dw0_std <= 0.0:
            raise ConfigError('kw0_std and dw0_std must be > 0')
        if not 1.0 <= self.hunt_crossley_exponent <= 2.0:
            raise ConfigError('hunt_crossley_exponent must be within 1..2, got '
                              f'{self.hunt_crossley_exponent}')

    def replace(self, **changes) -> EstimatorConfig:
        return replace(self, **changes)


def kernel_config(rig: Rig, cfg: EstimatorConfig, svf: SvfConfig | None = None) -> np.ndarray:
    """Pack rig and tuning into the kernels' configuration vector; ``svf``: the filter
    behind the update-law inputs (its delay matters to the contact and change detectors)."""
    svf = svf or SvfConfig()
    c = np.zeros(N_CFG)
    c[C_TS] = rig.ts
    c[C_NSUB] = cfg.n_substeps
    c[C_BELT] = 1.0 if cfg.belt_anticipation else 0.0
    c[C_ALPHA_K] = cfg.alpha_k
    c[C_ALPHA_D] = cfg.alpha_d
    c[C_RSTEP] = rig.r_resolution
    c[C_Q1STEP] = rig.q1_resolution
    c[C_Q2STEP] = rig.q2_resolution
    c[C_QUANT] = 1.0 if cfg.quantisation_aware else 0.0
    # the cap is a time: as many samples of the report's rate (QUANT_CAP_RATE), so the same
    # recording sampled faster is not read as one whose errors persist for less time
    c[C_QUANT_MAX] = cfg.quantisation_max_inflation * max(1.0, rig.sample_rate / QUANT_CAP_RATE)
    c[C_R_RDOT] = cfg.svf_velocity_noise
    c[C_USE_KVSA] = 1.0 if cfg.use_kvsa_measurement else 0.0
    c[C_TAU] = cfg.schedule_tau
    c[C_ALPHA_BOOST] = cfg.alpha_boost
    c[C_Q_BOOST] = cfg.q_boost
    c[C_KVSA_FLOOR] = 1e-3
    c[C_IV] = 1.0 if cfg.ul_instrument else 0.0
    c[C_PLAY] = cfg.backlash_width
    c[C_FRICTION] = cfg.coulomb_friction_torque
    c[C_RB] = cfg.belt_damping
    c[C_LIMIT] = cfg.spring_saturation_limit
    c[C_KSTOP] = cfg.spring_saturation_stop_stiffness
    c[C_EXPONENT] = cfg.hunt_crossley_exponent
    c[C_XW_STD] = cfg.wall_rest_std
    c[C_DET_K] = cfg.contact_threshold
    c[C_DET_MIN] = cfg.contact_torque_min
    c[C_RELEARN] = cfg.relearn_after
    c[C_KW0_STD] = cfg.kw0_std
    c[C_DW0_STD] = cfg.dw0_std
    c[C_XW_PRIOR] = rig.wall_rest
    c[C_UNILATERAL] = 1.0 if cfg.unilateral_wall else 0.0
    c[C_SVF_DELAY] = group_delay(svf.wn, svf.a)
    c[C_CHG_Z] = cfg.change_threshold
    c[C_CHG_T] = cfg.change_time
    c[C_CHG_WARM] = cfg.change_warmup
    c[C_CHG_FLOOR] = cfg.change_floor
    c[C_KW0] = cfg.kw0
    c[C_DW0] = cfg.dw0
    c[C_FADE_NIS] = cfg.fading_nis
    c[C_FADE_T] = cfg.fading_time
    c[C_TN_LEARN] = cfg.torque_noise_learn_time
    c[C_REP_EVERY] = max(1.0, round(REPEAT_SEARCH / rig.ts))
    # the drives' lag (``_drive``, ``ekf_predict``): its time constant and the velocity
    # error's decay over one sample (0: no lag)
    tau = rig.drive_time_constant
    c[C_DRIVE_TAU] = tau
    c[C_DRIVE_DECAY] = math.exp(-rig.ts / tau) if tau > 0.0 else 0.0
    return c


def torque_noise_in_use(cfg: EstimatorConfig, aux: np.ndarray) -> float:
    """The torque noise [Nm/sqrt(Hz)] the filter runs with: ``torque_noise``, raised where
    the output innovations said it is more (``_learn_torque_noise``)."""
    return cfg.torque_noise * math.exp(0.5 * aux[A_LTN])


def new_aux(found: bool = False) -> np.ndarray:
    """The kernels' bookkeeping vector; ``found``: the wall is taken as in touch already."""
    aux = np.zeros(N_AUX)
    aux[A_FOUND] = 1.0 if found else 0.0
    aux[A_Q1CELL] = math.nan
    aux[A_PASS] = -1.0
    return aux


def new_history(rig: Rig) -> np.ndarray:
    """The contact detector's ring buffer of (r [rad], T_w [Nm], r_dot [rad/s]) (SVF)."""
    return np.zeros((max(8, int(round(DETECT_WINDOW * rig.sample_rate))), 3))


# a sample's record for the re-run: z (4), u (4: setpoints, velocity errors), ul (N_UL), the
# earlier periods its readings repeat (``_repeats``), prior x, prior P
R_Z, R_U, R_UL = 0, 4, 8
R_REP = R_UL + N_UL
R_X = R_REP + 1
R_P = R_X + N_STATES
N_REC = R_P + N_STATES * N_STATES


def new_record(rig: Rig) -> np.ndarray:
    """The filter's record of its last samples (inputs and priors), RELIN_SPAN s of them (and
    at least the contact detector's window and a little more): a contact found in the data
    re-runs the filter from the sample the contact began, with the wall in the model, and
    again once its Kw is known (``_relinearise``)."""
    n = max(new_history(rig).shape[0] + 16, int(math.ceil(RELIN_SPAN * rig.sample_rate)))
    return np.zeros((n, N_REC))


def process_noise(cfg: EstimatorConfig, rig: Rig) -> np.ndarray:
    """Continuous process-noise spectral densities, diagonal (units^2 per s)."""
    q = np.zeros(N_STATES)
    q[IR] = 0.0
    q[IRD] = (cfg.torque_noise / rig.output_inertia) ** 2
    q[IQ1] = (cfg.q_velocity_noise * 0.01) ** 2
    q[IQ2] = cfg.q_velocity_noise ** 2
    q[IK] = cfg.kvsa_noise ** 2
    q[IKW] = cfg.kw_noise ** 2
    q[IDW] = cfg.dw_noise ** 2
    q[IXW] = cfg.wall_rest_noise ** 2 if cfg.wall_rest_std > 0.0 else 0.0
    return q


def initial_state(z: np.ndarray, rig: Rig, cfg: EstimatorConfig) -> tuple[np.ndarray, np.ndarray]:
    """(x0, P0) from the first measurement ``z = [r, q1, q2, ...]``."""
    x = np.zeros(N_STATES)
    x[IR], x[IQ1], x[IQ2] = z[0], z[1], z[2]
    # as the measurement reads it (ekf_update): at the spring's own deflection
    k0 = zero_deflection_stiffness(z[1], rig.spring_stiffness, rig.pivot_travel)
    x[IK] = k0 * math.cos(2.0 * spring_deflection(z[2] - z[0], k0, rig.belt_stiffness,
                                                  cfg.belt_anticipation))
    x[IKW], x[IDW] = cfg.kw0, cfg.dw0
    x[IXW] = rig.wall_rest
    p = np.array([rig.r_resolution ** 2, FRESH_RATE_STD ** 2, rig.q1_resolution ** 2,
                  rig.q2_resolution ** 2, (0.1 * x[IK] + 1.0) ** 2,
                  cfg.kw0_std ** 2, cfg.dw0_std ** 2, cfg.wall_rest_std ** 2,
                  rig.q1_resolution ** 2 / 12.0])
    return x, np.diag(p)


@njit(cache=True)
def _wall_force_est(x, r, rd, L):
    """(penetration [m], unclipped Kelvin-Voigt force [N]) of the estimated wall (Kw, Dw
    taken >= 0, as the dynamics take them) at output angle ``r``, rate ``rd``."""
    delta = r * L - x[IXW]
    kw = x[IKW] if x[IKW] > 0.0 else 0.0
    dw = x[IDW] if x[IDW] > 0.0 else 0.0
    return delta, kw * delta + dw * L * rd


@njit(cache=True)
def wall_contact(x, L):
    """1.0 when the estimated wall pulls on the output: penetration > 0 and the clipped
    force not at zero (a wall at rest with Kw = Dw = 0 counts: it has yet to be learnt)."""
    delta, f = _wall_force_est(x, x[IR], x[IRD], L)
    return 0.0 if delta <= 0.0 or f < 0.0 else 1.0


@njit(cache=True)
def _scalar_update(x, P, j, y, R, freeze, K):
    """Direct-state measurement of state j (``_pair_update`` with h = e_j)."""
    return _pair_update(x, P, j, j, 0.0, y, R, freeze, K)


@njit(cache=True)
def _pair_update(x, P, i, j, g, y, R, freeze, K):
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
    K[IQE] = 0.0            # considered, not estimated (``_q1_cell``)
    if freeze >= FREEZE_PLACE:
        K[IXW] = 0.0
        if freeze == FREEZE_WALL:
            K[IKW] = 0.0
            K[IDW] = 0.0
    for a in range(n):
        x[a] += K[a] * y
    for a in range(n):
        for b in range(n):
            P[a, b] = P[a, b] - K[a] * ph[b] - ph[a] * K[b] + K[a] * K[b] * S
    return S


@njit(cache=True)
def _q1_cell(x, P, cfg, aux):
    """Renew the pivot encoder's error ``q1_error`` [m] (its reading minus the pivot's
    position) once the pivot has moved a step from where the error was drawn.

    A parked pivot's reading is off by the same amount for as long as it stays parked (the
    drives hold it within a fraction of a step; the reading toggles between two counts at
    most), and the Kvsa reading K0(q1) cos(2 phi_s) with it: on the rig file's rig at
    Kvsa 400 the pivot sat 0.40 steps from its reading, the Kvsa reading 0.068 % low, in
    every recording. Taken as white noise that error averages away, and the filter took
    Kvsa, Kw and Dw to within 0.02 % while all three were 0.05-0.07 % off (24-bit output
    encoder, Dw 500: Dw's interval held the truth 14-17 % of the time). Held as a state, it
    is one draw, uniform over the step (variance step^2 / 12), and a new independent one
    once the pivot has moved on a step (the quantisation error of a moving encoder
    decorrelates over one step of travel). It is considered, not estimated (a Schmidt
    filter: zero gain, its covariance carried): the dynamics tell little about it, and
    estimated, the innovations of a wall change pushed it 2.4 steps off (a quantisation
    error is at most half a step) where nothing brought it back, Kw after a softer wall at
    14 bit 1 % off with its interval holding the truth 0-4 % of the time."""
    if abs(x[IQ1] - aux[A_Q1CELL]) < cfg[C_Q1STEP]:
        return
    aux[A_Q1CELL] = x[IQ1]
    for a in range(x.shape[0]):
        P[a, IQE] = 0.0
        P[IQE, a] = 0.0
    P[IQE, IQE] = cfg[C_Q1STEP] ** 2 / 12.0


@njit(cache=True)
def _project_state(x, P, j, bound):
    """Move the wall parameter ``x[j]`` onto ``bound`` along the covariance (the
    constrained least-squares estimate): the other wall parameter (Kw or Dw), correlated
    with it, moves with it; the output states are left as the update put them (moving
    them too took a 14-bit -1 mm offset's coverage from 100 to 2 %)."""
    d = x[j] - bound
    pjj = P[j, j]
    if pjj > 0.0:
        for a in (IKW, IDW):
            x[a] -= P[a, j] / pjj * d
    x[j] = bound


@njit(cache=True)
def _learn_torque_noise(aux, cfg, y, s):
    """Raise the torque noise where the output innovations say it is more than
    ``torque_noise`` (covariance matching, as a stochastic approximation of E[NIS] = 1):
    the log of its variance factor moves by ``Ts / torque_noise_learn_time (NIS - 1)``,
    ``NIS = y^2 / s`` for the output innovation ``y`` and its variance ``s``,
    per sample, the NIS clipped at TN_NIS_CLIP, the factor never below 1 (``torque_noise``
    is the least the rig has) nor above TN_MAX. The NIS is the innovation's against the
    prediction's variance and the reading's own, ``q^2 / 12`` (``ekf_update``), not the
    inflated one: the inflation stands for how long the error persists (its information),
    not for its size, and with it the NIS is 0.03 at 10 bit where the noise is right (0.9
    without). Learnt on a settled wall only (``change_warmup`` s in contact): a new or
    changed wall's innovations are its misfit, not the rig's noise.

    With more unmodelled torque than assumed the filter was sure of too little noise, and
    its fading read the innovations as a changing wall: a plant with 6 mNm/sqrt(Hz) for the
    default 2 (``benchmarks/noise_model.py``), 14 bit, 200 Hz, Kw ran away on two motions of
    three (-100 %, Dw 9000 N s/m; now -0.04 %, covered 94 %); the walls of ``tracking.py
    --false-changes`` with that torque re-learnt 113 times in 64 minutes (now 0); random rigs
    (``benchmarks/unseen.py --torque 0.006``) Kw covered >= 90 % of the time on 73 and
    74 of 120 (now 94 and 97; 112 with ``torque_noise`` 6 given). Learnt over 5 s instead
    of 1: 81 of 120; with the inflated variance, from the samples it does not inflate: 75.
    The quiet benchmarks' NIS so taken stays below 1 (0.5-0.6 at 14 bit, 0.9 at 10 bit),
    and they are as they were but for the 10-bit Dw, whose point estimate moves within
    its wide interval (benchmarks/accuracy.py, Kvsa 400: 2.63 [-4.6, 9.8] -> 6.18 [-1.6,
    13.9] for 2; with the parasitic effects the factor rises there, to 3 mNm/sqrt(Hz)).
    """
    if cfg[C_TN_LEARN] <= 0.0 or aux[A_CONTACT] == 0.0 or aux[A_TC] <= cfg[C_CHG_WARM]:
        return
    step = cfg[C_TS] / cfg[C_TN_LEARN] * (min(y * y / s, TN_NIS_CLIP) - 1.0)
    aux[A_LTN] = min(max(aux[A_LTN] + step, 0.0), TN_MAX)


@njit(cache=True)
def ekf_update(x, P, z, cfg, phys, aux, y_out, s_out):
    """Correct the prior at t(k) with ``z = [r, q1, q2, r_dot_svf]`` (NaN: missing).

    Writes the innovations and their variances to ``y_out``/``s_out`` (5 entries: r, q1, q2,
    r_dot, Kvsa; NaN where unused) and accumulates the NIS in ``aux``.
    """
    K = np.empty(x.shape[0])
    if aux[A_CONTACT] == 0.0:
        freeze = FREEZE_WALL
    elif x[IKW] < PLACE_HOLD_Z * math.sqrt(P[IKW, IKW]):
        freeze = 0 if aux[A_XWFREE] > 0.0 else FREEZE_PLACE
    else:
        freeze = 0
        aux[A_XWFREE] = 0.0     # Kw known: from here the place is the data's, and held
        if aux[A_PASS] == 0.0:
            aux[A_PASS] = 1.0   # ... and a slow contact is run again about it
    for i in range(5):
        y_out[i] = np.nan
        s_out[i] = np.nan
    rstep = cfg[C_RSTEP]
    ts = cfg[C_TS]
    # output encoder: quantisation-aware variance
    if not math.isnan(z[0]):
        R0 = rstep * rstep / 12.0
        R = R0
        if cfg[C_QUANT] > 0.0:
            speed = abs(x[IRD]) * ts
            n_corr = rstep / speed if speed > 0.0 else cfg[C_QUANT_MAX]
            R *= min(max(n_corr, 1.0), cfg[C_QUANT_MAX])
        y = z[0] - x[IR]
        y_out[0] = y
        s_out[0] = _scalar_update(x, P, IR, y, R, freeze, K)
        if cfg[C_FADE_T] > 0.0:
            aux[A_FNIS] += (y * y / s_out[0] - aux[A_FNIS]) * min(ts / cfg[C_FADE_T], 1.0)
        # against the reading's own variance: the inflation is its error's persistence
        _learn_torque_noise(aux, cfg, y, s_out[0] - R + R0)
    if not math.isnan(z[1]):
        y = z[1] - x[IQ1]
        y_out[1] = y
        s_out[1] = _scalar_update(x, P, IQ1, y, cfg[C_Q1STEP] ** 2 / 12.0, freeze, K)
    if not math.isnan(z[2]):
        y = z[2] - x[IQ2]
        y_out[2] = y
        s_out[2] = _scalar_update(x, P, IQ2, y, cfg[C_Q2STEP] ** 2 / 12.0, freeze, K)
    if not math.isnan(z[3]) and not math.isinf(cfg[C_R_RDOT]):
        y = z[3] - x[IRD]
        y_out[3] = y
        s_out[3] = _scalar_update(x, P, IRD, y, cfg[C_R_RDOT] ** 2, freeze, K)
    if cfg[C_USE_KVSA] > 0.0 and not (math.isnan(z[0]) or math.isnan(z[1])
                                      or math.isnan(z[2])):
        k, lp = phys[P_K], phys[P_L]
        phi = z[2] - z[0]
        k0 = zero_deflection_stiffness(z[1], k, lp)
        # Kvsa at the spring's own deflection (SPEC 1.1: phi = q2s - r), the belt's stretch
        # taken off: at the total q2 - r it read 2 phi^2 (1 - share^2) low
        phis = spring_deflection(phi, k0, phys[P_KB], cfg[C_BELT] > 0.0)
        c2, s2 = math.cos(2.0 * phis), math.sin(2.0 * phis)
        km = k0 * c2
        # encoder noise propagated through Kvsa(q1, q2, r) at that deflection: with the belt
        # in series (Kb (phi - phis) = K0/2 sin(2 phis)) phis moves Kb / (Kb + Kvsa) as fast
        # as phi, and with K0 by -sin(2 phis) / (2 (Kb + Kvsa))
        if cfg[C_BELT] > 0.0:
            den = phys[P_KB] + km
            dphis, dphis_dk0 = phys[P_KB] / den, -0.5 * s2 / den
        else:
            dphis, dphis_dk0 = 1.0, 0.0
        dq1 = dk0_dq1(z[1], k, lp) * (c2 - 2.0 * k0 * s2 * dphis_dk0)
        dphi = 2.0 * k0 * s2 * dphis
        # the pivot's error: persistent (``q1_error``, ``_q1_cell``), and a white share
        # for the reading's toggling between two counts
        R = (dq1 ** 2 * cfg[C_Q1STEP] ** 2 + dphi ** 2 * (cfg[C_Q2STEP] ** 2 + rstep ** 2)) / 12.0
        R += (cfg[C_KVSA_FLOOR] * (1.0 + abs(km))) ** 2
        _q1_cell(x, P, cfg, aux)
        y = km - x[IK]          # (q1_error's mean is zero: considered, never moved)
        y_out[4] = y
        s_out[4] = _pair_update(x, P, IK, IQE, dq1, y, R, freeze, K)
    # estimate projection onto Kw >= 0 (a wall does not push with its stiffness): a negative
    # Kw has no effect in the dynamics (clamped there), so left in the state it drifts where
    # the Jacobian says it matters and the prediction says it does not. Along the
    # covariance (``_project_state``): the bound alone left Dw where a negative Kw had been
    # compensating it, and a fresh 14-bit start on 200 N/m locked at Kw 0, Dw 600 +- 1.5 on
    # two of four motions
    if x[IKW] < 0.0:
        _project_state(x, P, IKW, 0.0)
    # ... and of Dw onto Dw >= 0 (a passive wall): the samples of a change itself (the force
    # drops or jumps at once) look like a wall that gives energy (a fresh Dw took that as
    # -50 N s/m with a tight interval at 14 bit), and a wall found with its position unknown
    # started at Dw -36 N s/m (14 bit). Clamped instead, a fresh 14-bit start took 34 s
    if x[IDW] < 0.0:
        _project_state(x, P, IDW, 0.0)
    # ... and of the wall position onto its prior's 3-sigma range: with a damping-dominated
    # wall (Dw 500) Kw, Dw and xw0 trade against each other at first, and xw0 ran 10 sigma
    # away (to -100 mm) while Kw fell to 30 N/m
    lo = cfg[C_XW_PRIOR] - 3.0 * cfg[C_XW_STD]
    hi = cfg[C_XW_PRIOR] + 3.0 * cfg[C_XW_STD]
    if x[IXW] < lo:
        x[IXW] = lo
    elif x[IXW] > hi:
        x[IXW] = hi
    nis = 0.0
    for i in range(3):
        if not math.isnan(y_out[i]):
            nis += y_out[i] * y_out[i] / s_out[i]
            aux[A_NNIS] += 1.0
    aux[A_NIS] += nis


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
def _hinge_fit(buf, nbuf, head, L, rstep, thr, ncorr):
    """The wall from the detector's history: the least-squares hinge of ``_hinge_sse`` (the
    wall's spring and damper starting at ``xw0``), over a grid of ``xw0``. ``head``: the
    ring slot written next, ``thr`` [Nm] the torque the contact was found above. Returns
    (xw0 [m], its std [m], the fit's Kw [N/m] and Dw [N s/m], whether the window has a
    kink); the std is a quarter of the width of the region within 2 sigma of the best fit,
    ``ncorr`` samples counted as one (the SVF's output is correlated over its delay: with
    each sample counted, a 12-bit contact found early was fitted 4.2 mm short with +-1.3 mm).

    The hinge is fitted to a free motion without torque of its own, unless that wall does
    not make the contact the detector found (its torque on the samples found above ``thr``
    is below it) and a wall on the free motion's own torque (``_free_torque``) does. At 12
    bit a contact found 0.6 mm in, in a window whose free motion carried +0.03-0.05 Nm,
    was fitted as a 22 N/m wall from 2.3 mm for 1000 N/m at 11 mm, width 0.83 mm, and the
    same motion against a wall at 15 mm from 2.5 mm (Kw -2.8 and -6.7 % at 60 s, outside
    their intervals; now -0.05 and -0.25 %). Not everywhere: at 10 bit the fit on the free
    motion's torque put the wall 0.13 mm further on average, Kw +0.23 +- 0.67 % at 60 s
    over the 36 offsets of ``benchmarks/first_contact.py`` instead of +0.11 +- 0.62 %; and
    with a free-motion damping term (``c r_dot``) instead of the constant an 11-bit wall
    was fitted 18.8 mm short (Kw -46 %).
    """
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


@njit(cache=True)
def _restart_wall(x, P, cfg, aux):
    """Learn Kw and Dw afresh (a new or changed wall, or a gone one back: in the model from
    here) as at a fresh start: from kw0, dw0 at their prior widths, cross-covariances
    cleared, the boost schedule restarted (``A_RELEARNT``: not faded at first, ``_fade``)."""
    aux[A_FOUND] = 1.0
    aux[A_RELEARNT] = 1.0
    aux[A_PASS] = -1.0
    x[IKW] = cfg[C_KW0]
    x[IDW] = cfg[C_DW0]
    for j in (IKW, IDW):
        for i in range(x.shape[0]):
            P[i, j] = 0.0
            P[j, i] = 0.0
    P[IKW, IKW] = cfg[C_KW0_STD] ** 2
    P[IDW, IDW] = cfg[C_DW0_STD] ** 2
    aux[A_TC] = 0.0
    aux[A_RUN] = 0.0
    aux[A_ABSENT] = 0.0
    aux[A_SEEN] = 0.0
    _reset_mean(aux)
    aux[A_DMAX] = 0.0


@njit(cache=True)
def _restart_output(x, P, cfg):
    """The lever's angle and rate at their fresh-start widths (``initial_state``), their
    cross-covariances cleared, where a changed or returning wall is learnt afresh. The
    change point is the likeliest sample, not a known one, and the state there may hold
    the change's first samples taken with the old wall; and a new wall met at speed sets
    the lever ringing (25-40 Hz after a returning wall at 10 bit), which a filter sure of
    the rate the old wall gave did not follow: its rate stayed near 0 for +-1 rad/s, the
    new Dw came out 16 +- 10 N s/m for 2, and Kw took 15 s to 2 % where a fresh start on
    the same samples took 7 s."""
    for j in (IR, IRD):
        for i in range(x.shape[0]):
            P[i, j] = 0.0
            P[j, i] = 0.0
    P[IR, IR] = cfg[C_RSTEP] ** 2
    P[IRD, IRD] = FRESH_RATE_STD ** 2


@njit(cache=True)
def _learn_free_noise(aux, tw):
    """One more sample ``tw`` [Nm] into the wall torque's free-motion mean square (a plain
    mean over the samples so far), and if negative into that of the negative samples
    (``_free_ms``)."""
    aux[A_NFREE] += 1.0
    aux[A_MS] += (tw * tw - aux[A_MS]) / aux[A_NFREE]
    if tw < 0.0:
        aux[A_NNEG] += 1.0
        aux[A_MSN] += (tw * tw - aux[A_MSN]) / aux[A_NNEG]


@njit(cache=True)
def _frozen_torque(x, ul, cfg, phys):
    """The SVF wall torque's error [Nm] a quantised output reading can hold for as long as
    the lever stays within a step: the spring's stiffness times half a step of the output
    encoder while the lever crosses less than one step in the SVF's delay, averaged down
    with the steps it crosses in it beyond. A lever at rest reads ``K e`` with ``e`` its
    (one, frozen) quantisation error, up to ``K q / 2`` (1.2 Nm at 10 bit, Kvsa 400): not
    noise to learn a threshold from, a bound to add to it."""
    ke = max(x[IK], 0.0)
    if cfg[C_BELT] > 0.0:
        ke = ke * phys[P_KB] / (ke + phys[P_KB])
    return 0.5 * ke * cfg[C_RSTEP] / max(_steps_crossed(ul[1], cfg), 1.0)


@njit(cache=True)
def _steps_crossed(rd, cfg):
    """Output encoder steps the lever crosses in the SVF's delay at ``rd`` [rad/s]: below
    one, a sample's quantisation error stays over more than the filter's memory."""
    q = cfg[C_RSTEP]
    return abs(rd) * cfg[C_SVF_DELAY] / q if q > 0.0 else 1.0


@njit(cache=True)
def _beyond_frozen(tw, frozen):
    """The wall torque ``tw`` [Nm] beyond what a frozen quantisation error explains
    (``_frozen_torque``), with its sign: what the free-motion noise is learnt from."""
    return math.copysign(max(abs(tw) - frozen, 0.0), tw)


@njit(cache=True)
def _contact_level(cfg, ms, frozen):
    """The wall torque [Nm] above which a sample counts towards a contact:
    ``contact_threshold`` RMS of the free-motion noise beyond the frozen quantisation
    error (``ms`` its mean square), at least ``contact_torque_min``, on top of that
    error's bound ``frozen``."""
    return frozen + max(cfg[C_DET_K] * math.sqrt(ms), cfg[C_DET_MIN])


@njit(cache=True)
def _free_ms(aux):
    """The free-motion wall torque's mean square [Nm^2] the contact thresholds are set by:
    the one over the samples below the threshold, or, where that is more than four times
    the one over the negative samples, the latter. A wall only pushes, so a negative wall
    torque is noise, and the free-motion noise is symmetric (over 20 s its negative half's
    RMS is within 10 % of the whole's at 10-14 bit, 200-1000 Hz, with and without the
    parasitic effects): an RMS twice its negative half's is a contact in the first window,
    whose torque rose slowly enough to stay below the threshold it raised (a 10-bit
    contact 0.33 s into a recording: RMS 0.48 Nm for 0.10, the threshold never crossed,
    no wall found in 60 s). The negative half alone, from a short window, errs both ways
    (high where a few frozen-cell errors at 10 bit are negative, and a weak contact is
    then never found; low where a 12-bit quantisation bump is positive, and found early),
    and a motion's first samples at 10 bit carry a positive spike that fools the ratio: so
    the contact detector consults it only once a whole window went by without a contact
    (over 240 random rigs and walls: detections before the contact 7 -> 0, Kw covered
    >= 90 % of the time on 224 -> 228; the 10-bit -1 mm offset's worst motion 4.7 -> 2.0 %)."""
    if aux[A_NNEG] > 0.0 and aux[A_MS] > 4.0 * aux[A_MSN]:
        return aux[A_MSN]
    return aux[A_MS]


@njit(cache=True)
def _watch_contact(x, P, ul, cfg, phys, aux, buf):
    """Contact detection from the data (SPEC 1.3: the wall is unknown).

    Until a contact is found the filter runs without a wall. The wall torque measured
    through the SVF, ``T_w``, is compared with its free-motion RMS; ``DETECT_SAMPLES`` in a
    row above ``contact_threshold`` times that RMS (and above ``contact_torque_min``) on
    top of the frozen quantisation error's bound (``_frozen_torque``; the RMS is learnt
    from what lies beyond it) make a contact. Its rest position is then fitted to the last
    ``DETECT_WINDOW`` s as a hinge and fused with the rig file's prior; Kw, Dw restart from
    their prior widths with the boost schedule (a new wall learns as fast as at a fresh
    start).

    A wall found is kept when the lever leaves it: the same object touched again goes on
    being learnt. Before, after ``relearn_after`` s out of contact the next contact was a new
    wall, so that a motion in and out of contact (the report's 0.5 Hz sine, the wall 1 mm off
    a 10 mm prior; ``benchmarks/reference.py``) learnt the wall afresh every cycle: 30 times
    in 60 s, Kw -2.2 % at 14 bit, -8.5 % at 10 bit at the end (now once: -0.04 %, -5.0 % +- 5 %
    at 10 bit, where the periodic motion tells the place little). A different wall there shows
    in the change detector (``_watch_change``), one further away as a wall not seen
    (``_watch_absence``), and after ``relearn_after`` s away the detector watches for one
    nearer: found where the kept one is not (its hinge fit more than 3 sd from the kept
    place), it is a new wall.
    """
    L = phys[P_LEVER]
    ts = cfg[C_TS]
    nb = buf.shape[0]
    if cfg[C_XW_STD] == 0.0:
        # the rig file's wall is exact, in the model from the start (also after the width
        # was set to 0 live) unless it went (_watch_absence); a new wall there shows in the
        # change detector's residual
        if aux[A_ABSENT] >= 0.0:
            aux[A_FOUND] = 1.0
        tw, rs = ul[5], ul[6]
        if aux[A_NFREE] < nb and not math.isnan(tw) and rs * L < x[IXW]:
            _learn_free_noise(aux, tw)      # for a gone wall's return
        return
    if aux[A_FOUND] > 0.0:
        if x[IR] * L - x[IXW] > 0.0:
            aux[A_OUT] = 0.0
            return
        aux[A_OUT] += ts
        if aux[A_OUT] <= cfg[C_RELEARN]:
            return
        if aux[A_OUT] - ts <= cfg[C_RELEARN]:
            # away from the wall: a known one is kept (the same object touched again; a
            # different one there shows in the change detector, one further away as a wall
            # not seen, _watch_absence), and the detector watches for one nearer
            aux[A_ABOVE] = 0.0
            aux[A_NBUF] = 0.0
    tw, rs = ul[5], ul[6]
    if math.isnan(tw) or math.isnan(rs):
        return
    head = int(aux[A_HEAD])
    buf[head, 0], buf[head, 1], buf[head, 2] = rs, tw, ul[1]
    aux[A_HEAD] = (head + 1) % nb
    aux[A_NBUF] = min(aux[A_NBUF] + 1.0, nb)
    # the negative half is consulted once a whole window went by without a contact
    ms = _free_ms(aux) if aux[A_NFREE] >= nb else aux[A_MS]
    frozen = _frozen_torque(x, ul, cfg, phys)
    thr = _contact_level(cfg, ms, frozen)
    if tw > thr:
        aux[A_ABOVE] += 1.0
    else:
        # the noise level, from the first window of free motion only: a threshold that kept
        # learning would climb with a slowly rising contact torque and never be crossed
        aux[A_ABOVE] = 0.0
        if aux[A_NFREE] < nb:
            _learn_free_noise(aux, _beyond_frozen(tw, frozen))
    # a contact needs some free motion to judge the noise by, or a whole window in touch
    # (a recording that starts in contact)
    if not ((aux[A_ABOVE] >= DETECT_SAMPLES and aux[A_NFREE] >= nb // 2)
            or aux[A_ABOVE] >= nb):
        return
    # the fit is judged by the torque beyond the frozen quantisation error
    xh, sh, hkw, hdw, kink = _hinge_fit(buf, int(aux[A_NBUF]), int(aux[A_HEAD]), L,
                                        cfg[C_RSTEP], thr - frozen,
                                        max(cfg[C_SVF_DELAY] / ts, 1.0))
    # the SVF rounds the hinge (the filtered torque of a hinge lies above the hinge of the
    # filtered angle), which moves the fitted wall nearer by up to the distance the lever
    # travels in the filter's delay: that is the fit's width at least
    sh = math.sqrt(sh * sh + (abs(ul[1]) * L * cfg[C_SVF_DELAY]) ** 2)
    if aux[A_FOUND] > 0.0:
        aux[A_OUT] = 0.0
        aux[A_ABOVE] = 0.0
        if abs(xh - x[IXW]) <= 3.0 * math.sqrt(sh * sh + P[IXW, IXW]):
            return              # the known wall, met a little before its estimated place
    # where the wall is goes to ekf_step in x and P, which re-runs the window from the
    # contact and starts Kw, Dw there (_place_wall); this step's prediction is discarded
    aux[A_FOUND] = 1.0
    aux[A_OUT] = 0.0
    aux[A_TC] = 0.0
    aux[A_CONTACTS] += 1.0
    aux[A_HKW], aux[A_HDW] = hkw, hdw
    aux[A_XWFREE] = 0.0 if kink else 1.0
    for i in range(x.shape[0]):
        P[i, IXW] = 0.0
        P[IXW, i] = 0.0
    s0 = cfg[C_XW_STD]
    m0 = cfg[C_XW_PRIOR]
    w = s0 * s0 / (s0 * s0 + sh * sh)
    x[IXW] = m0 + w * (xh - m0)
    P[IXW, IXW] = s0 * s0 * sh * sh / (s0 * s0 + sh * sh)
    aux[A_REWIND] = 1.0


@njit(cache=True)
def _watch_change(x, P, ul, cfg, phys, aux):
    """Wall change detection while in contact (the wall is not constant: SPEC 1.3).

    The residual ``e = T_w - L F_hat`` compares the wall torque measured through the SVF
    with the torque the current estimate gives for the same SVF-filtered r, r_dot (so both
    carry the filter's delay). Its RMS is learnt in contact once the estimate has settled
    (``change_warmup`` s after a start); a residual beyond ``change_threshold`` RMS on one
    side for ``change_time`` s is a changed wall, learnt afresh from the sample it most
    likely changed at (``_rerun_changed``). A converged filter's residual changes sign with
    the noise; a wrong wall's residual does not. A run, once begun, goes on while the
    residual stays on its side beyond ``CHANGE_HOLD`` of the bound: a softer wall held
    deep and still at 10 bit gives a residual of about the bound itself (4 RMS of the SVF
    torque's noise there), which dipped inside it every few samples; undetected, Kw drifted
    from 1000 to 794 +- 22 N/m in 4 s for a true 200 (2 of 40 random motions). With the
    hold: 4 -> 1 of 80 softer-wall steps uncounted (that one re-learnt by fading), false
    changes 4 -> 6 in 64 minutes of unchanging walls; at 0.5: 0 of 80, but 10. A change
    too small for the run test on every sample (a softer wall met a few mm deep at 10 bit)
    shows in the residual averaged over ``CHANGE_WINDOW`` s (``_mean_residual_z``); until
    that average is sure, Kw's interval is held to the Kw it implies (``_hold_implied_kw``).
    """
    if cfg[C_CHG_T] <= 0.0 or aux[A_CONTACT] == 0.0 or math.isnan(ul[5]):
        aux[A_RUN] = 0.0
        return
    n_learn = 1.0 / cfg[C_TS]
    if aux[A_NE] < n_learn and aux[A_TC] < cfg[C_CHG_WARM]:
        aux[A_NE] = 0.0
        aux[A_EVAR] = 0.0
        aux[A_RUN] = 0.0
        _reset_mean(aux)
        return
    L = phys[P_LEVER]
    rs, rd = ul[6], ul[1]
    t_hat = L * _wall_force_hat(x, rs, rd, L, cfg[C_UNILATERAL] > 0.0)
    e = ul[5] - t_hat
    if aux[A_NE] < n_learn:                 # the first second: plain mean
        aux[A_NE] += 1.0
        aux[A_EVAR] += (e * e - aux[A_EVAR]) / aux[A_NE]
        return
    # the residual's spread: the noise learnt (kept over restarts: the rig's noise does
    # not change with the wall) and the estimate's own uncertainty, g P g' with g the
    # torque's slopes in Kw, Dw, xw0 (wide right after a restart: no warm-up needed there).
    # Not while a fading episode widens Kw, Dw on a settled wall (nor while its widening is
    # being forgotten, FADE_GAP): that width is the change's symptom, not knowledge, and
    # with it in the spread the residual fell inside the bound and the run was lost (the
    # wall then re-learnt by fading alone, slower)
    g1, g2, g3 = L * (rs * L - x[IXW]), L * L * rd, -L * max(x[IKW], 0.0)
    if t_hat == 0.0 or (aux[A_FADED] > 0.0 and aux[A_TC] > cfg[C_CHG_WARM]):
        g1, g2, g3 = 0.0, 0.0, 0.0
    var_p = (g1 * g1 * P[IKW, IKW] + g2 * g2 * P[IDW, IDW] + g3 * g3 * P[IXW, IXW]
             + 2.0 * (g1 * g2 * P[IKW, IDW] + g1 * g3 * P[IKW, IXW] + g2 * g3 * P[IDW, IXW]))
    sd = max(math.sqrt(aux[A_EVAR] + max(var_p, 0.0)), cfg[C_CHG_FLOOR] * abs(t_hat))
    # the average is for changes the run test cannot see: it calls one only where the run
    # test has not (beyond its bound for twice change_time: a change the run test sees is
    # learnt from the run's change point), not while a run is on nor from a sample beyond
    # the run test's bound, not within change_warmup of a (re)start (a Dw 500 wall re-learnt
    # called a change 3-16 sd out every 0.1-0.3 s while it settled) and not from samples
    # where the clip is on (the SVF's rounding of the clipped force is no change)
    zm = _mean_residual_z(e, rd, var_p, t_hat, cfg, aux)
    _hold_implied_kw(x, P, zm, aux[A_RUN] == 0.0 and abs(e) <= cfg[C_CHG_Z] * sd, cfg, aux)
    aux[A_CRUN] = aux[A_CRUN] + 1.0 if zm > CHANGE_Z_MEAN else 0.0
    if (aux[A_CRUN] * cfg[C_TS] >= 2.0 * cfg[C_CHG_T] and aux[A_RUN] == 0.0
            and abs(e) <= cfg[C_CHG_Z] * sd
            and aux[A_TC] >= max(cfg[C_CHG_WARM], CHANGE_WINDOW)):
        # the change lies somewhere in the window, mostly before the record: the wall is
        # learnt afresh from the record's oldest sample
        _reset_mean(aux)
        _count_change(aux)
        _request_change_rerun(aux, cfg, CHANGE_WINDOW / cfg[C_TS])
        return
    z = cfg[C_CHG_Z]
    held = e * aux[A_RUN] > 0.0 and abs(e) > CHANGE_HOLD * z * sd
    if abs(e) <= z * sd and not held:
        aux[A_RUN] = 0.0
        # slow, gated update: a change's own residual never enters (nor one whose average
        # over the window is half-way to a change)
        if zm <= 0.5 * CHANGE_Z_MEAN:
            aux[A_EVAR] += (e * e - aux[A_EVAR]) * cfg[C_TS] / 5.0
        return
    if e * aux[A_RUN] < 0.0:
        aux[A_RUN] = 0.0
    aux[A_RUN] += 1.0 if e > 0.0 else -1.0
    if abs(aux[A_RUN]) * cfg[C_TS] < cfg[C_CHG_T]:
        return
    # The wall is learnt afresh from the sample the change most likely came at, among those
    # from the run's start back three SVF delays (by which the torque residual lags the
    # wall): ekf_step restores the recorded state there (r, r_dot not yet bent by the
    # misfit) and re-runs the samples since with Kw, Dw from kw0, dw0 at their prior widths
    # and the boost schedule restarted (_rerun_changed). Measured over nine random motions
    # (benchmarks/tracking.py) against the last versions: a stiffer wall restarted in place
    # with the means kept: 200 -> 1000 N/m at 10 bit 1.43 -> 0.19 s median to 2 %, Dw 19.7
    # -> 2.7 at the end (its interval held 2 on no sample before); on the 0.5 Hz sine over 40
    # phases the same worst (3.2 % at 2.5-3.5 s), median 0.96 -> 0.60 %. A softer wall
    # re-run from one SVF delay before the run: see _rerun_changed. Tried and dropped:
    # restarting in place from kw0 (a 14-bit step settled at Kw 80, Dw 220 with tight
    # intervals: the misfit had bent r_dot), a least-squares fit of the run's residuals
    # (over 0.1 s of SVF-delayed signals a stiffness step leaks into the damping term),
    # resetting only the parameter the fit named (a damping step was named a stiffness
    # step), the re-run started from a Bayesian least-squares fit of the wall torque since
    # the change (the output rings after a step: Dw 130 +- 0.7 for a true 2), keeping Dw's
    # mean at the re-run (a lost contact at 10 bit ended at Kw -44 % twice in six motions),
    # a two-sided CUSUM of the residual (normalised by its learnt long-run spread) instead of
    # the run test: sensitive to the 2-RMS shift of a soft wall at 10 bit, but 94 false
    # restarts in 32 minutes of unchanging walls (h 20), 8 at h 40, against 2 for the run
    # test; and a likelihood check every 0.25 s of a wall learnt afresh over the record
    # (restarts every 0.5-1 s on unchanging 10-bit walls at 10 nats, 1-4 a minute at 60: the
    # quantised innovations do not make a calibrated likelihood)
    _count_change(aux)
    _request_change_rerun(aux, cfg, abs(aux[A_RUN]))


@njit(cache=True)
def _reset_mean(aux):
    """The change test's averages (``_mean_residual_z``) start again."""
    aux[A_CW] = 0.0
    aux[A_CM] = 0.0
    aux[A_CQ] = 0.0
    aux[A_CT] = 0.0
    aux[A_CRUN] = 0.0
    aux[A_WIDE] = 0.0
    aux[A_QUIET] = 0.0
    aux[A_QBEFORE] = 0.0


@njit(cache=True)
def _hold_implied_kw(x, P, zm, quiet, cfg, aux):
    """While the averaged residual stands beyond CHANGE_Z_WIDEN sd (``zm``) for twice
    ``change_time`` and the change tests have not called a change (``quiet``: no run of the
    run test on, this sample within its bound), Kw's 95 % interval is held wide enough to
    hold the Kw that average implies, ``Kw (1 + m / T)`` with ``m`` the averaged residual and
    ``T`` the averaged wall torque: the interval says what the residual says before a test
    is sure (never wider than the prior). Not for an average within CHANGE_WIDEN_MIN of the
    wall torque: that is the model's own error (a settled Dw 500 wall at 14 bit leaves 1.2-2
    % with the average 2-3.7 sd out; widened from there, Kw wandered from -0.04 to -0.46 %
    at 60 s on 2 of 9 motions). Only after the average was within CHANGE_Z_WIDEN for
    QUIET_BEFORE s in contact: a changed wall is a fit that was good and went bad, a
    model's own error is there from the start (on the bundled recordings it leaves an
    average of 25-40 % of the wall torque at 3-4 sd for seconds on end, and without this
    condition the extended estimator of ``vss analyze`` went from 999 / 999 / 1001 to 1005
    / 998 / 989 N/m; with it, as before). The average's own spread keeps the estimate's
    share it had before (``_mean_residual_z``, ``A_WIDE``): the width so added is the
    symptom, not knowledge."""
    if aux[A_TC] < max(cfg[C_CHG_WARM], CHANGE_WINDOW):
        aux[A_WIDE] = 0.0
        aux[A_QUIET] = 0.0
        return
    if zm <= CHANGE_Z_WIDEN:
        aux[A_WIDE] = 0.0
        aux[A_QUIET] += cfg[C_TS]
        return
    if aux[A_WIDE] == 0.0:
        aux[A_QBEFORE] = aux[A_QUIET]
        aux[A_QUIET] = 0.0
    aux[A_WIDE] += 1.0
    if not quiet or _widening(cfg, aux) == 0.0:
        return
    m, tbar = aux[A_CM] / aux[A_CW], aux[A_CT] / aux[A_CW]
    if abs(m) <= CHANGE_WIDEN_MIN * tbar:
        return
    sd = min(max(x[IKW], 0.0) * abs(m) / max(tbar, 1e-300) / Z95, cfg[C_KW0_STD])
    sf = sd / math.sqrt(max(P[IKW, IKW], 1e-300))
    if sf > 1.0:
        _scale_state(P, IKW, sf)


@njit(cache=True)
def _widening(cfg, aux):
    """1.0 while the averaged residual has stood beyond CHANGE_Z_WIDEN of its sd for twice
    ``change_time`` (``_hold_implied_kw`` may hold Kw's interval wide; the average's spread
    keeps the estimate's share from before)."""
    return 1.0 if (aux[A_WIDE] * cfg[C_TS] >= 2.0 * cfg[C_CHG_T]
                   and aux[A_QBEFORE] >= QUIET_BEFORE) else 0.0


@njit(cache=True)
def _mean_residual_z(e, rd, var_p, t_hat, cfg, aux):
    """The change test's second half: the torque residual ``e`` [Nm] averaged over the last
    ``CHANGE_WINDOW`` s in contact (exponentially), in standard deviations of that average
    (0 until the window holds one independent sample). Its variance: the learnt noise
    (``A_EVAR``) over the independent samples in the window, and the estimate's own
    uncertainty ``var_p`` [Nm^2] (the same for every sample, not averaged down), and at
    least ``change_floor`` of the average wall torque ``t_hat`` [Nm] (the model's own error,
    as in the run test: a settled Dw 500 wall at 14 bit left an average of 0.035 Nm, 3-4
    sd); a sample where the wall torque is 0 (clipped) weighs nothing. The
    reading's quantisation error stays while the lever is within a step: a sample is taken
    as correlated with its neighbours over the SVF's delay or the time the lever (at ``rd``
    [rad/s]) takes to cross a step of the output encoder, whichever is longer, and weighted
    by the share of an independent sample it is (a lever at rest, which reads one error for
    as long as it rests, next to nothing). A softer wall met a few mm deep at 10 bit leaves
    a residual of 1-2 RMS of the noise on every sample, which the run test (4 RMS for
    ``change_time``) never sees; averaged over a second it stands 4-6 sd out (a 1000 ->
    200 N/m step on a slow multi-sine, ``benchmarks/reference.py``; before the step within
    0.6 sd), once the residual's noise is not learnt from it: beyond half of
    ``CHANGE_Z_MEAN`` the noise is not updated (with it, its RMS rose from 0.38 to 0.55 Nm
    after the step and the average stayed within 3.7 sd)."""
    a = cfg[C_TS] / CHANGE_WINDOW
    crossed = _steps_crossed(rd, cfg)
    tq = CHANGE_WINDOW
    if crossed * CHANGE_WINDOW > cfg[C_SVF_DELAY]:
        tq = min(cfg[C_SVF_DELAY] / min(crossed, 1.0), CHANGE_WINDOW)
    w = cfg[C_TS] / tq if t_hat != 0.0 else 0.0
    aux[A_CW] += a * (w - aux[A_CW])
    aux[A_CM] += a * (w * e - aux[A_CM])
    aux[A_CT] += a * (w * abs(t_hat) - aux[A_CT])
    if _widening(cfg, aux) == 0.0:
        aux[A_CQ] += a * (max(var_p, 0.0) - aux[A_CQ])
    n = aux[A_CW] / a               # independent samples in the window
    if n < 1.0:
        return 0.0
    m = aux[A_CM] / aux[A_CW]
    sd = max(math.sqrt(aux[A_EVAR] / n + aux[A_CQ]), cfg[C_CHG_FLOOR] * aux[A_CT] / aux[A_CW])
    return abs(m) / max(sd, 1e-300)


@njit(cache=True)
def _request_change_rerun(aux, cfg, run):
    """Ask ekf_step to re-learn the wall from where it changed: ``run`` samples found it,
    and the SVF's delay lies before them (``_rerun_changed``)."""
    aux[A_REWIND] = -(run + math.ceil(cfg[C_SVF_DELAY] / cfg[C_TS]))


@njit(cache=True)
def _count_change(aux):
    """One wall change more (a new wall learnt), unless a fading episode counted this one
    already in the last second."""
    if aux[A_FADED] < 0.0:
        return
    aux[A_CHANGES] += 1.0
    aux[A_CONTACTS] += 1.0


@njit(cache=True)
def _scale_state(P, j, g):
    """P <- D P D with D = ``g`` on state ``j``: its variance g^2 times, its covariances with
    the other states g times (the correlations kept)."""
    for i in range(P.shape[0]):
        P[i, j] *= g
        P[j, i] *= g


@njit(cache=True)
def _fade_wall(P, lam, cfg):
    """Widen Kw and Dw by the fading factor ``lam`` (variance; at most FADE_MAX a step,
    never wider than the prior): P <- D P D with D = sqrt(lam) on the wall rows. Returns
    the factor Kw's variance got."""
    lam = min(lam, FADE_MAX)
    kw_factor = 1.0
    for j, w0 in ((IKW, cfg[C_KW0_STD]), (IDW, cfg[C_DW0_STD])):
        sf = min(math.sqrt(lam), w0 / math.sqrt(max(P[j, j], 1e-300)))
        if sf > 1.0:
            _scale_state(P, j, sf)
            if j == IKW:
                kw_factor = sf * sf
    return kw_factor


@njit(cache=True)
def _fade(P, cfg, aux, contact):
    """Fading memory for the wall (a strong tracking filter's fading factor, on the wall
    parameters only), on the predicted covariance: output innovations whose moving NIS
    exceeds ``fading_nis`` say the wall model is wrong now, so Kw and Dw forget in
    proportion (per step at most by FADE_MAX, and never wider than the prior: the filter
    stays numerically sound at a violent step, where the NIS reaches 1e4).

    A fading episode that widens Kw's variance by FADE_CHANGE (for a wall learnt for
    ``change_warmup`` s) is a change the residual test may not have called (the wall
    re-learnt on the way): it counts as one, once, until a quiet second (``A_FADED`` < 0
    counts that second down). An episode's widening is forgotten over ``FADE_GAP`` s of
    quiet steps, not at the first: the moving NIS of a changed wall dips below the bound
    now and then, and with the sum reset at each dip a 200 -> 1000 N/m step on the sine,
    re-learnt by fading, went uncounted (2 of 287 change times from 12.5 to 30 s; live:
    ``wall_changes`` 0 in two CI runs of the wall-change test).

    A change so counted is learnt afresh from its likeliest sample (``_rerun_changed``,
    from the episode's start ``A_FADEN`` samples back), as one the residual test found: only
    counted, the fading's own excursions stayed in the estimate. With Kw and Dw widened to
    their priors and Kw held at 0 by its projection, an 11-bit stiffer wall took Dw to
    475 +- 47 N s/m for 2 in 0.2 s (Dw covered 17.9 % of the time after it, still 14 at 60 s;
    now 100 %); a 10-bit lost contact's lever ringing took Dw to 46 +- 20 and the wall back
    1 s later was not seen (Kw covered 84.7 %; now 100 %). False changes in 64 minutes of
    unchanging walls: 6 before, 6 after (``benchmarks/tracking.py --false-changes``).

    A wall re-learnt from kw0, dw0 at a change or a return (``A_RELEARNT``) is not faded in
    its first ``FADE_GATE`` s in contact: its Kw and Dw are at their prior widths already,
    and the large innovations then are the linearisation about a Kw still +-3000 N/m wide
    in a lever the change set ringing (some 27 Hz after a stiffer wall, 7 samples a period
    at 200 Hz), not a wall that changed again; faded, Kw and Dw stayed at their prior widths
    and each sample moved them by as much: a 12-bit 200 -> 1000 N/m step took Dw to 250-720
    +- 47 N s/m for 2 within 0.5 s on 4 of 9 motions (Kw between 0 and 3800 N/m from sample
    to sample), back by 5 s (Dw covered 87.9 % of the time on the worst; now 100 %, Kw
    within 2 % in 0.04 s median, 0.06 s worst, for 0.61 and 2.35 s). A wall the contact
    detector placed (``_place_wall``: from the hinge fit's Kw, Dw) is faded from the first
    sample as before: not fading any wall for 0.25 s took two more of 120 random rigs below
    90 % coverage and a third from 54 to 29 % (``benchmarks/unseen.py``), and the 14-bit
    place 0.3 s after the contact +0.11 -> +0.52 mm (``benchmarks/first_contact.py``).
    0.25 and 0.5 s measured alike but for a 12-bit
    lost contact (0.92 and 0.55 s median to 2 %, 1.28 before); 2 s (the change test's
    warm-up) left an 11-bit returning wall at -10 % (Kw covered 0 %).
    """
    learning = aux[A_RELEARNT] > 0.0 and aux[A_TC] <= FADE_GATE
    if (contact > 0.0 and not learning and cfg[C_FADE_T] > 0.0
            and aux[A_FNIS] > cfg[C_FADE_NIS]):
        lnf = math.log(_fade_wall(P, aux[A_FNIS] / cfg[C_FADE_NIS], cfg))
        if aux[A_FADED] < 0.0:
            aux[A_FADED] = -1.0
        else:
            if aux[A_FADED] == 0.0:
                aux[A_FADEN] = 0.0
            aux[A_FADED] += lnf
            aux[A_FADEN] += 1.0
            if aux[A_FADED] > FADE_CHANGE and aux[A_TC] > cfg[C_CHG_WARM]:
                _count_change(aux)
                aux[A_FADED] = -1.0
                if aux[A_REWIND] == 0.0:
                    _request_change_rerun(aux, cfg, aux[A_FADEN])
    elif aux[A_FADED] > 0.0:
        aux[A_FADEN] += 1.0
        aux[A_FADED] *= math.exp(-cfg[C_TS] / FADE_GAP)
        if aux[A_FADED] < 0.01:     # a widening by 1 %: the episode is over
            aux[A_FADED] = 0.0
    else:
        aux[A_FADED] = min(aux[A_FADED] + cfg[C_TS], 0.0)


@njit(cache=True)
def _watch_absence(x, P, ul, cfg, phys, aux):
    """A wall gone while in contact (the object taken away: SPEC 1.3) is a new wall when
    one comes back. In contact, the wall is *not seen* while the largest wall torque its
    95 % interval allows, ``L (delta (Kw + 2 sd) + L |r_dot| (Dw + 2 sd))``, stays below
    the torque residual's noise RMS that the change detector learnt: no wall this estimate
    could tell from noise, and neither Kw nor Dw is 3 sd above zero. ``relearn_after`` s of
    that and the wall is *gone*: out of the model (as out of contact: Kw, Dw wait at their
    prior, nothing is learnt from r moving freely beyond where the wall was) until one is
    found again, by the contact detector when the position is unknown, else by
    ``_watch_return``. Before, the wall stayed in the model, learnt afresh once: r, free,
    deep beyond the wall's place told Kw = 0 within a second (+- 13 N/m), and a 200 N/m wall
    that came back there at 10 bit (its torque 2 RMS of the residual) was learnt at the
    process noise's pace (Kw 116 +- 12 after 29 s; with the change point found by
    likelihood, four of nine motions ended with no interval holding the truth). At 2 sd a
    fresh Kw decaying towards 0 after the wall went (Kw 13 +- 7 at 20 mm) flickered as
    seen and the wall never went before the next came. The torque the interval allows is
    taken at the deepest the lever went into this wall since it was learnt afresh
    (``A_DMAX``), not at the current depth: a weak wall learnt afresh and met only 1-3 mm
    deep (200 N/m at 10 bit, Kw 240 +- 124) is below the noise there whatever it is, and
    was taken for gone within 0.5 s and never found again."""
    if aux[A_ABSENT] < 0.0:
        if cfg[C_XW_STD] == 0.0:
            _watch_return(ul, cfg, phys, aux, x[IXW])
        return
    if aux[A_CONTACT] == 0.0 or aux[A_NE] < 1.0 / cfg[C_TS]:
        return
    sk = math.sqrt(max(P[IKW, IKW], 0.0))
    sd = math.sqrt(max(P[IDW, IDW], 0.0))
    L = phys[P_LEVER]
    delta = x[IR] * L - x[IXW]
    aux[A_DMAX] = max(aux[A_DMAX], abs(delta))
    bound = L * (aux[A_DMAX] * (max(x[IKW], 0.0) + 2.0 * sk)
                 + L * abs(x[IRD]) * (max(x[IDW], 0.0) + 2.0 * sd))
    if x[IKW] > 3.0 * sk or x[IDW] > 3.0 * sd or bound >= math.sqrt(aux[A_EVAR]):
        aux[A_ABSENT] = 0.0
        return
    aux[A_ABSENT] += cfg[C_TS]
    if aux[A_ABSENT] > cfg[C_RELEARN]:
        _restart_wall(x, P, cfg, aux)       # at the prior, out of the model till seen
        aux[A_ABSENT] = -1.0
        aux[A_FOUND] = 0.0


@njit(cache=True)
def _watch_return(ul, cfg, phys, aux, xw):
    """A gone wall at the rig file's (exact) place is back when the wall torque measured
    through the SVF exceeds ``contact_threshold`` times its RMS while the wall was not seen
    (and ``contact_torque_min``) with r beyond the wall, ``DETECT_SAMPLES`` in a row: it is
    then learnt afresh from the sample it most likely came at (``_rerun_changed``). Unlike
    the contact detector's (``_watch_contact``) the level has no frozen quantisation term:
    the lever is beyond the wall's known place, and with it a 200 N/m wall back at 31 s at
    10 bit was found at 31.77 s instead of before 31.4 s."""
    tw, rs = ul[5], ul[6]
    if math.isnan(tw):
        return
    if aux[A_NFREE] < 0.5 * DETECT_WINDOW / cfg[C_TS]:
        _learn_free_noise(aux, tw)  # no free motion seen before: its noise learnt here first
        return
    level = _contact_level(cfg, _free_ms(aux), 0.0)
    if rs * phys[P_LEVER] <= xw or tw <= level:
        aux[A_SEEN] = 0.0
        if abs(tw) <= level:                # slow, gated: a returning wall never enters
            aux[A_MS] += (tw * tw - aux[A_MS]) * cfg[C_TS] / 5.0
            if tw < 0.0:
                aux[A_MSN] += (tw * tw - aux[A_MSN]) * cfg[C_TS] / 2.5
        return
    aux[A_SEEN] += 1.0
    if aux[A_SEEN] >= DETECT_SAMPLES:
        aux[A_CONTACTS] += 1.0
        _request_change_rerun(aux, cfg, aux[A_SEEN])


@njit(cache=True)
def _spring_accel(r, q2, kv, u2, cfg, J, dvsa, kb, belt):
    """The spring's (through play and belt) share of the output's acceleration, split as
    ``a - b r_dot``: ``a`` [rad/s^2] (spring torque and the belt damping's drive), ``b``
    [1/s] (the output's and the belt's damping), at (r, q2, Kvsa); with their partials
    ``da/dr, da/dq2, da/dKvsa, db/dKvsa`` and the spring's own deflection ``phi_s`` with
    its slopes in the deflection past the play and in Kvsa, and that slope ``dpe``."""
    phi = q2 - r
    # play (dead zone on the total deflection), spring torque through the belt
    hp = 0.5 * cfg[C_PLAY]
    if phi > hp:
        pe, dpe = phi - hp, 1.0
    elif phi < -hp:
        pe, dpe = phi + hp, 1.0
    else:
        pe, dpe = 0.0, 0.0
    tau_s, dtau_dpe, dtau_dk = spring_torque_exact(kv, kb, pe, belt)
    # the spring's own deflection and its slopes in pe and Kvsa
    if belt:
        phi_s, dps_dpe, dps_dkv = pe - tau_s / kb, 1.0 - dtau_dpe / kb, -dtau_dk / kb
    else:
        phi_s, dps_dpe, dps_dkv = pe, 1.0, 0.0
    if not math.isinf(cfg[C_LIMIT]):
        # the spring's share of the total deflection reaches the limit at lt; beyond
        # it the stop stiffens the (linearised) series stiffness ke to kss
        kvp = kv if kv > 1e-9 else 1e-9
        lt = cfg[C_LIMIT] * (kvp + kb) / kb if belt else cfg[C_LIMIT]
        if abs(pe) > lt:
            if belt:
                ke, dke = kvp * kb / (kvp + kb), kb * kb / ((kvp + kb) ** 2)
            else:
                ke, dke = kv, 1.0
            kst = kv + cfg[C_KSTOP]
            kss = kst * kb / (kst + kb) if belt else kst
            sg = 1.0 if pe > 0.0 else -1.0
            ex = pe - sg * lt
            tau_s += (kss - ke) * ex
            dtau_dpe += kss - ke
            dkss = kb * kb / ((kst + kb) ** 2) if belt else 1.0
            dlt = cfg[C_LIMIT] / kb if belt else 0.0
            dtau_dk += (dkss - dke) * ex - (kss - ke) * sg * dlt
    # belt damping seen at the output, for slow motion: Rb (Kvsa / (Kvsa + Kb))^2
    de, dde = 0.0, 0.0
    if cfg[C_RB] > 0.0 and dpe > 0.0:
        kvq = kv if kv > 1e-9 else 1e-9
        if belt:
            fr = kvq / (kvq + kb)
            de = cfg[C_RB] * fr * fr
            dde = cfg[C_RB] * 2.0 * fr * kb / ((kvq + kb) ** 2)
        else:
            de = cfg[C_RB]
    a = (tau_s + de * u2) / J
    b = (dvsa + de) / J
    return (a, b, -dtau_dpe * dpe / J, dtau_dpe * dpe / J, (dtau_dk + dde * u2) / J, dde / J,
            phi_s, dps_dpe, dps_dkv, dpe)


@njit(cache=True)
def _wall_accel(r, kw, dw, xw0, c, cfg, L, J):
    """The wall's share of the output's acceleration, split as ``a - b r_dot`` (zero unless
    ``c``, in contact and not clipped): Kelvin-Voigt, or Hunt-Crossley with exponent n. The
    dynamics see a passive wall (Kw, Dw >= 0): an estimate that strays negative stays
    visible in the state but cannot make the predicted output unstable; the partials keep
    the unclamped slope so the data can pull it back. Returns (a, b, the elastic force
    [N], the force per unit r_dot [N s/rad], da/dr, da/dKw, da/dxw0, db/dr, db/dDw,
    db/dxw0)."""
    if c == 0.0:
        return 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0
    dwp = dw if dw > 0.0 else 0.0
    kwp = kw if kw > 0.0 else 0.0
    delta = r * L - xw0
    nexp = cfg[C_EXPONENT]
    if nexp != 1.0:
        dn = delta ** nexp
        ddn = nexp * delta ** (nexp - 1.0)
        dmul, ddmul = dn, ddn
    else:
        dn, ddn, dmul, ddmul = delta, 1.0, 1.0, 0.0
    return (-kwp * dn * L / J, dwp * dmul * L * L / J, kwp * dn, dwp * dmul * L,
            -kwp * ddn * L * L / J, -dn * L / J, kwp * ddn * L / J,
            dwp * ddmul * L * L * L / J, dmul * L * L / J, -dwp * ddmul * L * L / J)


@njit(cache=True)
def _bilinear_force_var(P, L):
    """Variance [N^2] of the Kelvin-Voigt wall force's second-order error in Kw and the
    wall's position: ``Kw (r L - xw0)`` is bilinear in them, and the product of their errors,
    which the linearised filter leaves out, has the variance ``P_KK P_xx + P_Kx^2`` (the
    Gaussian second-order filter's term ``tr(H P H P) / 2`` for that pair). At a first
    contact both are uncertain and the force pins only their product at one penetration;
    without the term the filter took the contact's onset as knowing xw0 to 0.18 mm after
    30 ms (24 bit, a 3810 N/m wall placed 1 mm near: Kw 10 % off at 5 sd a second later).
    Zero with the position known."""
    return P[IKW, IKW] * P[IXW, IXW] + P[IKW, IXW] * P[IKW, IXW]


@njit(cache=True)
def _wall_force_hat(x, r, rd, L, unilateral):
    """The estimate's wall force [N] at output angle ``r``, rate ``rd``."""
    delta, f = _wall_force_est(x, r, rd, L)
    if delta <= 0.0:
        return 0.0
    return 0.0 if (f < 0.0 and unilateral) else f


@njit(cache=True)
def _project(old, new):
    if new >= 0.0:
        return new
    return old if old < 0.0 else 0.0


@njit(cache=True)
def ekf_predict(x, P, u, ul, cfg, phys, qc, aux, buf):
    """Predict from t(k) to t(k+1) in place.

    ``u = [u1, u2, e1, e2]``: the drives' setpoints in effect over the interval [m/s,
    rad/s] and their velocity errors at its start (``_drive``), ``ul = [T_w_dot, r_dot,
    r_ddot, q2_dot, q2_ddot]`` the update-law inputs from the SVF (NaN: update law off this
    step; ``update_law.wall_torque_rate``), ``qc``
    the continuous process-noise densities (``process_noise``), ``aux`` the bookkeeping
    (``new_aux``) and ``buf`` the contact detector's history (``new_history``).
    """
    _watch_contact(x, P, ul, cfg, phys, aux, buf)
    _watch_change(x, P, ul, cfg, phys, aux)
    _watch_absence(x, P, ul, cfg, phys, aux)
    n = N_STATES
    ts = cfg[C_TS]
    k, lp, J, dvsa, kb = phys[P_K], phys[P_L], phys[P_J], phys[P_DVSA], phys[P_KB]
    L = phys[P_LEVER]
    belt = cfg[C_BELT] > 0.0
    found = aux[A_FOUND] > 0.0
    unilateral = cfg[C_UNILATERAL] > 0.0
    if not found:
        contact = 0.0
    elif unilateral:
        contact = wall_contact(x, L)
    else:
        contact = 1.0 if x[IR] * L - x[IXW] > 0.0 else 0.0
    aux[A_CONTACT] = contact
    # sub-steps: the configured number, or more while a stiff damper is in contact, so that
    # h (Dvsa + Dw L^2) / J <= SUBSTEP_DAMPING: at Dw 500 N s/m (14 bit, 400 Hz) 8 sub-steps
    # gave 0.58, the implicit step's decay 13 % off, and Kw, Dw came out 0.2-0.4 % off with
    # intervals of 0.1 % (coverage down to 19 %)
    nsub = int(cfg[C_NSUB])
    if contact > 0.0:
        rate = (dvsa + max(x[IDW], 0.0) * L * L) / J
        nsub = max(nsub, min(int(math.ceil(ts * rate / SUBSTEP_DAMPING)), MAX_SUBSTEPS))
    h = ts / nsub
    F = np.eye(n)
    tmp = np.empty((n, n))
    rowr, rowrd, rowk = np.empty(n), np.empty(n), np.empty(n)
    half = 0.5 * h
    gh = np.zeros(n)   # d rd_half / d x of a sub-step
    # the drives' velocity errors decay by ``decay`` per sub-step; ``share``: a sub-step's
    # mean of the error as a share of its value at the sub-step's start (``_drive``)
    tau = cfg[C_DRIVE_TAU]
    decay = math.exp(-h / tau) if tau > 0.0 else 0.0
    share = tau / h * (1.0 - decay)
    # the spring's share at a sub-step's end is the next one's start (computed once)
    as1, bs1, das1_r, das1_q2, das1_k, dbs1_k = 0.0, 0.0, 0.0, 0.0, 0.0, 0.0
    phi_s1, dps_dpe1, dps_dkv1, dpe1 = 0.0, 0.0, 0.0, 0.0
    for sub in range(nsub):
        r, rd, q1, q2, kv, kw, dw, xw0 = x[0], x[1], x[2], x[3], x[4], x[5], x[6], x[7]
        u1, u2 = u[0] + u[2] * share, u[1] + u[3] * share
        share *= decay
        # Stoermer-Verlet with the damping split trapezoidally: a half kick with the forces
        # and the damping at the start (explicit), the drift, a half kick with the forces at
        # the end and the damping at the end velocity (implicit). Second order: symplectic
        # Euler with implicit damping (stop 18) put the damping force a sub-step off the
        # position's, which a brisk motion against a stiff damper reads as stiffness (a
        # 1 kHz recording at Dw 108 N s/m, 1.8 Hz, the plant 16 times finer: Kw +0.5 %, the
        # unknown position +0.085 mm at 8 sub-steps, 3-4 sd off; 64 sub-steps: within
        # 0.02 %; now within 0.1 % at 4).
        if sub == 0:
            as0, bs0, das0_r, das0_q2, das0_k, dbs0_k, phi_s, dps_dpe, dps_dkv, dpe = \
                _spring_accel(r, q2, kv, u2, cfg, J, dvsa, kb, belt)
        else:
            as0, bs0, das0_r, das0_q2, das0_k, dbs0_k = as1, bs1, das1_r, das1_q2, das1_k, dbs1_k
            phi_s, dps_dpe, dps_dkv, dpe = phi_s1, dps_dpe1, dps_dkv1, dpe1
        c0 = 1.0 if found and r * L - xw0 > 0.0 else 0.0
        aw0, bw0, fe0, fd0, daw0_r, daw0_kw, daw0_xw, dbw0_r, dbw0_dw, dbw0_xw = \
            _wall_accel(r, kw, dw, xw0, c0, cfg, L, J)
        if c0 > 0.0 and unilateral and fe0 + fd0 * rd < 0.0:
            # the string cannot push: with the force clipped at zero the output moves free
            c0 = 0.0
            aw0, bw0, fe0, fd0, daw0_r, daw0_kw, daw0_xw, dbw0_r, dbw0_dw, dbw0_xw = \
                _wall_accel(r, kw, dw, xw0, c0, cfg, L, J)
        bd0 = bs0 + bw0
        rd_half = rd + half * (as0 + aw0 - bd0 * rd)
        r_new = r + h * rd_half
        q2_new = q2 + h * u2
        # Kvsa rate through q1, q2, r (SPEC 2.2) and its partials, at the start
        k0 = zero_deflection_stiffness(q1, k, lp)
        k0p = dk0_dq1(q1, k, lp)
        k0pp = d2k0_dq1(q1, k, lp)
        cs, sn = math.cos(2.0 * phi_s), math.sin(2.0 * phi_s)
        w = u2 - rd
        # Kvsa = K0(q1) cos(2 phi_s): phi_s moves at ws, the share of the deflection's rate
        # the belt leaves it (and with q1 through K0); partials exact (test_ekf's
        # finite differences)
        if belt:
            dd = kb + k0 * cs
            ws = (kb * w - 0.5 * k0p * sn * u1) / dd
            dws_dps = (-k0p * cs * u1 + 2.0 * k0 * sn * ws) / dd
            dws_dq1 = (-0.5 * k0pp * sn * u1 - ws * k0p * cs) / dd
            dws_dw = kb / dd
        else:
            ws, dws_dps, dws_dq1, dws_dw = w, 0.0, 0.0, 1.0
        kdot = k0p * cs * u1 - 2.0 * k0 * sn * ws
        dkd_dps = -2.0 * k0p * sn * u1 - 4.0 * k0 * cs * ws - 2.0 * k0 * sn * dws_dps
        dkd_drd = 2.0 * k0 * sn * dws_dw
        dkd_dq1 = k0pp * cs * u1 - 2.0 * k0p * sn * ws - 2.0 * k0 * sn * dws_dq1
        dkd_dq2 = dkd_dps * dps_dpe * dpe
        dkd_dk = dkd_dps * dps_dkv
        kv_new = kv + h * kdot
        # the second half kick, at the drifted state
        (as1, bs1, das1_r, das1_q2, das1_k, dbs1_k, phi_s1, dps_dpe1, dps_dkv1,
         dpe1) = _spring_accel(r_new, q2_new, kv_new, u2, cfg, J, dvsa, kb, belt)
        c1 = 1.0 if found and r_new * L - xw0 > 0.0 else 0.0
        aw1, bw1, fe1, fd1, daw1_r, daw1_kw, daw1_xw, dbw1_r, dbw1_dw, dbw1_xw = \
            _wall_accel(r_new, kw, dw, xw0, c1, cfg, L, J)
        den = 1.0 + half * (bs1 + bw1)
        rd_new = (rd_half + half * (as1 + aw1)) / den
        if c1 > 0.0 and unilateral and fe1 + fd1 * rd_new < 0.0:
            # clipped as above, decided with the velocity the implicit half ends at (a
            # complementarity)
            c1 = 0.0
            aw1, bw1, fe1, fd1, daw1_r, daw1_kw, daw1_xw, dbw1_r, dbw1_dw, dbw1_xw = \
                _wall_accel(r_new, kw, dw, xw0, c1, cfg, L, J)
            den = 1.0 + half * (bs1 + bw1)
            rd_new = (rd_half + half * (as1 + aw1)) / den
        stuck = False
        fimp = h * cfg[C_FRICTION] / (J * den)
        if fimp > 0.0:
            # implicit stick-slip, as in the plant
            if abs(rd_new) <= fimp:
                rd_new, stuck = 0.0, True
            else:
                rd_new = rd_new - fimp if rd_new > 0.0 else rd_new + fimp
        # Jacobian of this sub-step: only the rows of r, r_dot and Kvsa differ from the
        # identity, so F <- Fh F updates just those three rows (the hot path of the step).
        # gh: d rd_half / d x; the end's partials go through r_new, q2_new, Kvsa_new
        for j in range(n):
            gh[j] = 0.0
        gh[IR] = half * (das0_r + daw0_r - dbw0_r * rd)
        gh[IRD] = 1.0 - half * bd0
        gh[IQ2] = half * das0_q2
        gh[IK] = half * (das0_k - dbs0_k * rd)
        gh[IKW] = half * daw0_kw
        gh[IDW] = -half * dbw0_dw * rd
        gh[IXW] = half * (daw0_xw - dbw0_xw * rd)
        # the end's slopes; with the velocity after friction (the friction impulse's own
        # slope through den makes that exact)
        e_r = half * (das1_r + daw1_r - dbw1_r * rd_new)
        e_q2 = half * das1_q2
        e_k = half * (das1_k - dbs1_k * rd_new)
        e_kw = half * daw1_kw
        e_dw = -half * dbw1_dw * rd_new
        e_xw = half * (daw1_xw - dbw1_xw * rd_new)
        for j in range(n):
            f_h = 0.0
            for m in range(n):
                f_h += gh[m] * F[m, j]
            f_r = F[IR, j] + h * f_h
            f_k = F[IK, j] + h * (dkd_drd * F[IRD, j] + dkd_dq1 * F[IQ1, j]
                                  + dkd_dq2 * (F[IQ2, j] - F[IR, j]) + dkd_dk * F[IK, j])
            if stuck:
                f_rd = 0.0
            else:
                f_rd = (f_h + e_r * f_r + e_q2 * F[IQ2, j] + e_k * f_k + e_kw * F[IKW, j]
                        + e_dw * F[IDW, j] + e_xw * F[IXW, j]) / den
            rowr[j] = f_r
            rowrd[j] = f_rd
            rowk[j] = f_k
        for j in range(n):
            F[IR, j] = rowr[j]
            F[IRD, j] = rowrd[j]
            F[IK, j] = rowk[j]
        x[IR] = r_new
        x[IRD] = rd_new
        x[IQ1] = q1 + h * u1
        x[IQ2] = q2_new
        x[IK] = kv_new
    # wall parameters: update law (frozen out of contact)
    tau = cfg[C_TAU]
    boost_decay = math.exp(-aux[A_TC] / tau)
    if contact > 0.0:
        aux[A_TC] += ts
        if not math.isnan(ul[0]):
            ab = 1.0 + (cfg[C_ALPHA_BOOST] - 1.0) * boost_decay
            ak, ad = cfg[C_ALPHA_K] * ab, cfg[C_ALPHA_D] * ab
            tdot, rd_s, rdd_s = ul[0], ul[1], ul[2]
            # regressors: r_dot, r_ddot (SPEC 2.3), or their instruments q2_dot, q2_ddot.
            # T_w_dot contains -Kvsa_eff r_dot, so with a noisy SVF r_dot the product e r_dot
            # has a bias -Kvsa_eff var(r_dot) that drags Kw far down (errors in variables);
            # the motor-side q2 derivatives move with r_dot but carry none of its noise.
            if cfg[C_IV] > 0.0:
                pk, pd = ul[3], ul[4]
            else:
                pk, pd = rd_s, rdd_s
            kw, dw = x[IKW], x[IDW]
            L2 = L * L
            e = tdot - L2 * (kw * rd_s + dw * rdd_s)
            # normalised gradient step: the discrete update law stays stable for any alpha
            # (the Euler step of the continuous law diverges once Ts alpha L^2 r_ddot^2 > 2,
            # which SVF noise at 10 bit reaches); the continuous-time Lyapunov argument of
            # SPEC 2.3 holds with the positive, time-varying gain alpha / norm.
            norm = 1.0 + ts * L2 * (ak * abs(pk * rd_s) + ad * abs(pd * rdd_s))
            gk, gd = ts * ak / norm, ts * ad / norm
            # projection onto the passive wall (Kw, Dw >= 0): the law never pushes an
            # estimate below zero (standard parameter projection of adaptive control)
            x[IKW] = _project(kw, kw + gk * e * pk)
            x[IDW] = _project(dw, dw + gd * e * pd)
            # The law enters as a known input: its dependence on Kw, Dw through e is left
            # out of F on purpose. Kept in, the contraction 1 - g L^2 r_dot^2 shrinks P as if
            # the law brought information, and the intervals become overconfident.
    # the wall force's second-order error, from the prior (before P is propagated)
    vf = _bilinear_force_var(P, L) if contact > 0.0 and cfg[C_EXPONENT] == 1.0 else 0.0
    # P <- F P F' + Q Ts. F is the identity but in the rows of r, r_dot and Kvsa (the
    # sub-steps'), so only those rows of F P and those columns of (F P) F' are products
    # (a third of the two full products' work; the same numbers)
    for i in range(n):
        if i == IR or i == IRD or i == IK:
            for j in range(n):
                acc = 0.0
                for m in range(n):
                    acc += F[i, m] * P[m, j]
                tmp[i, j] = acc
        else:
            for j in range(n):
                tmp[i, j] = P[i, j]
    for i in range(n):
        for j in range(n):
            if j == IR or j == IRD or j == IK:
                acc = 0.0
                for m in range(n):
                    acc += tmp[i, m] * F[j, m]
                P[i, j] = acc
            else:
                P[i, j] = tmp[i, j]
    _fade(P, cfg, aux, contact)
    if vf > 0.0:
        # as an acceleration error held over the interval: on r_dot and r
        g = ts * L / J
        P[IRD, IRD] += g * g * vf
        P[IR, IRD] += 0.5 * ts * g * g * vf
        P[IRD, IR] += 0.5 * ts * g * g * vf
        P[IR, IR] += 0.25 * ts * ts * g * g * vf
    qb = 1.0 + (cfg[C_Q_BOOST] - 1.0) * boost_decay
    for i in range(n):
        q = qc[i] * ts
        if i == IRD:
            q = q * math.exp(aux[A_LTN])    # the torque noise learnt (_learn_torque_noise)
        elif i == IKW or i == IDW:
            q = q * qb * contact
        elif i == IXW:
            # the wall's position is a constant: its random walk is only there to let the
            # errors of the first contact's linearisation (Kw xw0 is a product, and both
            # start uncertain) out again. A steady 1e-4 m/sqrt(s) walk (stop 15) let xw0
            # follow the residuals with a lag, which looks like damping: Dw 3.8 for 2 at
            # 14 bit, Dw's interval holding the truth 0-28 % of the time; decaying, Dw
            # 2.1-2.6 as with the position known, xw0 within 0.016 mm. Decaying with the
            # boost schedule (2 s, stop 16-19) it still did so in the first 10 s: Dw's
            # interval held the truth 84-89 % of the time on two 14-bit +-1 mm motions; over
            # XW_WALK_TIME 90.8-100 %, the random rigs of benchmarks/unseen.py as covered
            q = q * math.exp(-aux[A_TC] / XW_WALK_TIME) * contact
        P[i, i] += q
    # keep P exactly symmetric
    for i in range(n):
        for j in range(i + 1, n):
            s = 0.5 * (P[i, j] + P[j, i])
            P[i, j] = s
            P[j, i] = s
    return F


@njit(cache=True)
def _place_wall(x, P, aux, xw, pxw, kw, dw, cfg):
    """The wall as the detector found it, on a state from before the contact: learnt afresh
    at the prior widths, but linearised about ``kw``, ``dw`` (the hinge fit's Kw, Dw; the
    estimate's in ``_relinearise``) instead of kw0, dw0.
    At Kw ~ 0 the wall position has no effect in the linearised model, so the first samples
    moved xw0, Kw and Dw along the wrong lines: at 14 bit a +1 mm wall ran to xw0 14 mm with
    Dw 74 in the first 0.1 s and Kw's interval lay beside the truth for 10 s. The means are
    the data's, the widths the prior's (Kw 3000 N/m for an interval of 2 at the end): next
    to nothing is counted twice."""
    _restart_wall(x, P, cfg, aux)
    aux[A_RELEARNT] = 0.0           # the means are the fit's, not kw0, dw0
    for i in range(x.shape[0]):
        P[i, IXW] = 0.0
        P[IXW, i] = 0.0
    P[IXW, IXW] = pxw
    x[IXW] = xw
    # within two prior widths: a fit on the few samples beyond a quantised kink can be as
    # steep as they like (60 000 N/m for 1000, 10 bit, the wall 2 mm in: a start 20 prior
    # widths off that the data never pulled back)
    x[IKW] = min(kw, cfg[C_KW0] + 2.0 * cfg[C_KW0_STD])
    x[IDW] = min(dw, cfg[C_DW0] + 2.0 * cfg[C_DW0_STD])


@njit(cache=True)
def _restore(x, P, rec, k):
    """The prior recorded at ring slot ``k``."""
    n = x.shape[0]
    for i in range(n):
        x[i] = rec[k, R_X + i]
        for j in range(n):
            P[i, j] = rec[k, R_P + i * n + j]


@njit(cache=True)
def _same_readings(rec, a, b):
    """Whether ring slots ``a`` and ``b`` recorded the same r, q1, q2 bit for bit (a missing
    reading is never the same)."""
    for i in range(3):
        if not rec[a, R_Z + i] == rec[b, R_Z + i]:
            return False
    return True


@njit(cache=True)
def _repeats(rec, h, cfg, aux):
    """The earlier periods the readings of ring slot ``h`` (this sample) repeat bit for bit.

    A recording whose motion is periodic in whole samples on a rig quieter than a step of
    its encoders (a simulated plant, a well-servoed sine) reads the same counts every period:
    the same quantisation errors again, not new ones. Taken as new, 30 periods of the
    report's 0.5 Hz sine at 14 bit / 400 Hz (the place unknown, the wall 1 mm nearer than
    the prior) put the place 18 um (3 sd) off and Kw's interval held the truth 48 % of the
    time; the wall 1 mm further read Dw 2.72 [2.35, 3.10] for 2 (at 0.5037 Hz: Kw covered
    100 %, Dw 2.10 [1.72, 2.47]). The period is searched for every
    REPEAT_SEARCH s (the last REPEAT_WINDOW samples, the lever moving, found again that many
    samples back), then followed sample by sample until a reading differs."""
    nr = rec.shape[0]
    fill = int(aux[A_HFILL])
    p = int(aux[A_PERIOD])
    if p > 0:
        k = (h - p) % nr
        if p < fill and _same_readings(rec, h, k):
            return rec[k, R_REP] + 1.0
        aux[A_PERIOD] = 0.0
        aux[A_PSEARCH] = 0.0
        return 0.0
    aux[A_PSEARCH] += 1.0
    if aux[A_PSEARCH] < cfg[C_REP_EVERY]:
        return 0.0
    aux[A_PSEARCH] = 0.0
    w = REPEAT_WINDOW
    moving = False      # a lever at rest repeats its reading: ``n_corr``'s share
    for b in range(1, min(w, fill)):
        if rec[(h - b) % nr, R_Z] != rec[h, R_Z]:
            moving = True
            break
    if not moving:
        return 0.0
    for p in range(w, fill - w + 1):
        b = 0
        while b < w and _same_readings(rec, (h - b) % nr, (h - b - p) % nr):
            b += 1
        if b == w:
            aux[A_PERIOD] = p
            return rec[(h - p) % nr, R_REP] + 1.0
    return 0.0


@njit(cache=True)
def _repeated_wall(P, m):
    """The covariance given out for a sample whose readings repeat ``m`` earlier periods bit
    for bit (``_repeats``): N = m + 1 copies of one period's likelihood have its maximum (the
    estimate, which the filter's passes over the copies iterate towards) and N times its
    information (the filter's P, which stays the filter's own): the wall states' variances
    N times the filter's, their covariances with the other states sqrt(N) times."""
    g = math.sqrt(m + 1.0)
    for i in WALL_STATES:
        _scale_state(P, i, g)


@njit(cache=True)
def _last_repeats(aux, rec):
    """The earlier periods the last recorded sample's readings repeat (``_repeats``)."""
    return rec[(int(aux[A_HHEAD]) - 1) % rec.shape[0], R_REP]


@njit(cache=True)
def _rerun(x, P, rec, h, back, restart_at, cfg, phys, qc, aux, buf):
    """Run the recorded samples from ``back`` samples ago up to this one (ring slot ``h``)
    again from ``x``, ``P``; the wall is learnt afresh (``_restart_wall``) at ``restart_at``
    samples ago (-1: not). Returns the log-likelihood of the innovations (up to a constant)."""
    nr = rec.shape[0]
    zz, uu, ll = np.empty(4), np.empty(4), np.empty(N_UL)
    y, sv = np.empty(5), np.empty(5)
    loglik = 0.0
    for b in range(back, -1, -1):
        if b == restart_at:
            _restart_wall(x, P, cfg, aux)
            _restart_output(x, P, cfg)
        k = (h - b) % nr
        for i in range(4):
            zz[i] = rec[k, R_Z + i]
        for i in range(4):
            uu[i] = rec[k, R_U + i]
        for i in range(N_UL):
            ll[i] = rec[k, R_UL + i]
        ekf_update(x, P, zz, cfg, phys, aux, y, sv)
        for i in range(5):
            if not math.isnan(y[i]):
                loglik -= 0.5 * (y[i] * y[i] / sv[i] + math.log(sv[i]))
        ekf_predict(x, P, uu, ll, cfg, phys, qc, aux, buf)
    return loglik


@njit(cache=True)
def _reach(aux, buf):
    """The recorded samples a detection's re-run may go back over: the contact detector's
    window and a little more (the record is longer for ``_relinearise``; a change searched
    over more of it cost 32 re-runs of as many samples)."""
    return min(int(aux[A_HFILL]), buf.shape[0] + 16)


@njit(cache=True)
def _rerun_changed(x, P, rec, h, back_run, cfg, phys, qc, aux, buf):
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
    d = int(math.ceil(cfg[C_SVF_DELAY] / cfg[C_TS]))
    fill = _reach(aux, buf)
    hi = min(back_run + 2 * d, fill - 1)
    lo = max(min(back_run - d, hi), 0)
    stride = max(1, (hi - lo + CHANGE_CANDIDATES) // CHANGE_CANDIDATES)
    aux[A_RUN] = 0.0
    aux[A_SEEN] = 0.0
    aux0, buf0 = aux.copy(), buf.copy()
    k_hi = (h - hi) % nr
    best, best_ll = hi, -math.inf
    for c in range(hi, lo - 1, -stride):
        aux[:] = aux0
        buf[:, :] = buf0
        _restore(x, P, rec, k_hi)
        ll = _rerun(x, P, rec, h, hi, c, cfg, phys, qc, aux, buf)
        if ll > best_ll:
            best, best_ll = c, ll
    aux[:] = aux0
    buf[:, :] = buf0
    _restore(x, P, rec, k_hi)
    _rerun(x, P, rec, h, hi, best, cfg, phys, qc, aux, buf)
    aux[A_REWIND] = 0.0           # (a detection within the re-run: of samples done now)


@njit(cache=True)
def _drive(u, cfg, aux, out):
    """The drives over the coming interval into ``out`` = [u1, u2, e1, e2]: the (delayed)
    setpoints ``u`` in effect over it [m/s, rad/s] and the motors' velocity errors at its
    start (velocity minus setpoint), which decay with the rig's first-order lag
    ``drive_time_constant`` (the velocities kept in ``aux``, at the setpoints from the first
    sample on). ``ekf_predict`` integrates the decaying error exactly over each sub-step:
    over sub-step j the mean velocity is ``u + e tau/h (1 - exp(-h/tau)) exp(-j h/tau)``.
    Taken as the setpoints themselves with the lag added to the delay (before stop 19), the
    motors' motion came out of phase and amplitude by the lag's second order, which a brisk
    motion reads as a stiffness about the mean position: with the wall's position unknown
    Kw +0.65 % and the position +0.11 mm, 11-14 sd off, on the ideal 14-bit rig at 1.5 Hz.
    With the interval's mean velocity given to every sub-step (stops 19-20) the motors'
    path within a sample was a chord of the lagging one and the spring torque off by a
    share of the lag's second order in phase with the acceleration, read as a softer,
    nearer wall, growing with (frequency x sample time)^2: a 3.7 Hz multisine at 400 Hz
    with the position unknown gave Kw -2.8 % on the ideal rig and -2.0 % at 14 bit, 15 and
    9 sd off (the lag set to 0 in plant and filter: +0.01 %)."""
    if math.isnan(u[0]) or math.isnan(u[1]):
        out[0], out[1], out[2], out[3] = u[0], u[1], 0.0, 0.0
        return
    if aux[A_VSET] == 0.0:
        aux[A_V1], aux[A_V2], aux[A_VSET] = u[0], u[1], 1.0
    for i in range(2):
        err = aux[A_V1 + i] - u[i]
        out[i] = u[i]
        out[2 + i] = err
        aux[A_V1 + i] = u[i] + err * cfg[C_DRIVE_DECAY]


@njit(cache=True)
def _relinearise(x, P, rec, h, cfg, phys, qc, aux, buf):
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
    aux[A_PASS] = -1.0
    back = int(aux[A_NSAMP] - 1.0 - aux[A_CSAMP])      # samples back to the contact
    if back >= int(aux[A_HFILL]) - 1 or back * cfg[C_TS] < RELIN_AFTER:
        return
    kw, dw, xw = x[IKW], x[IDW], x[IXW]
    _restore(x, P, rec, (h - back) % rec.shape[0])
    _place_wall(x, P, aux, xw, aux[A_PXW], kw, dw, cfg)
    aux[A_XWFREE] = aux[A_KINKLESS]         # the place as free (or held) as at the contact
    _rerun(x, P, rec, h, back, -1, cfg, phys, qc, aux, buf)


@njit(cache=True)
def ekf_step(x, P, z, u_cmd, ul, cfg, phys, qc, aux, buf, rec, y_out, s_out, x_post, P_post):
    """One sample: record it, correct with ``z`` (NaN: missing), write the posterior to
    ``x_post``/``P_post``, predict to the next sample.

    When this step found a contact in the data, the filter goes back to the recorded
    sample before the contact began (the estimate's r first beyond the found wall) and runs
    the recorded samples again with the wall in the model: without it, the samples between
    the contact and its (SVF-delayed) detection were explained without a wall, and the
    filter started the wall from a state that had absorbed it (on the ideal rig Kw ran away).
    When it detected a softer (or vanished) wall (``_watch_change``) or a gone wall's
    return (``_watch_return``), the filter goes back to the sample the change most likely
    came at and re-runs the samples since with the wall learnt afresh
    (``_rerun_changed``). The posteriors already given out stay as they were. ``u_cmd``: the
    setpoints in effect over the coming interval (the drives' lag is applied here).
    """
    nr = rec.shape[0]
    n = x.shape[0]
    h = int(aux[A_HHEAD])
    for i in range(4):
        rec[h, R_Z + i] = z[i]
    u = rec[h, R_U:R_U + 4]         # the drives' setpoints and lag, recorded for a re-run
    _drive(u_cmd, cfg, aux, u)
    for i in range(N_UL):
        rec[h, R_UL + i] = ul[i]
    for i in range(n):
        rec[h, R_X + i] = x[i]
        for j in range(n):
            rec[h, R_P + i * n + j] = P[i, j]
    aux[A_HHEAD] = (h + 1) % nr
    aux[A_HFILL] = min(aux[A_HFILL] + 1.0, nr)
    aux[A_NSAMP] += 1.0
    m = _repeats(rec, h, cfg, aux)
    rec[h, R_REP] = m
    ekf_update(x, P, z, cfg, phys, aux, y_out, s_out)
    x_post[:] = x
    P_post[:, :] = P
    if m > 0.0:
        _repeated_wall(P_post, m)
    ekf_predict(x, P, u, ul, cfg, phys, qc, aux, buf)
    rewind = aux[A_REWIND]
    if rewind == 0.0 and aux[A_PASS] != 1.0:
        return
    aux[A_REWIND] = 0.0
    fill = _reach(aux, buf)
    nis, nnis = aux[A_NIS], aux[A_NNIS]
    if rewind == 0.0:             # a slow contact's second pass
        _relinearise(x, P, rec, h, cfg, phys, qc, aux, buf)
    elif rewind < 0.0:            # a changed wall: back to where it most likely changed
        _rerun_changed(x, P, rec, h, min(int(-rewind), fill - 1), cfg, phys, qc, aux, buf)
    else:                         # a contact: back to the estimate's r first beyond it
        xw, pxw = x[IXW], P[IXW, IXW]
        L = phys[P_LEVER]
        back = 0                  # samples back from this one (0: this one)
        while back < fill - 1:
            if rec[(h - back) % nr, R_X + IR] * L <= xw:
                break
            back += 1
        _restore(x, P, rec, (h - back) % nr)
        _place_wall(x, P, aux, xw, pxw, aux[A_HKW], aux[A_HDW], cfg)
        aux[A_CSAMP] = aux[A_NSAMP] - 1.0 - back
        aux[A_PXW] = pxw
        aux[A_KINKLESS] = aux[A_XWFREE]
        aux[A_PASS] = 0.0
        _rerun(x, P, rec, h, back, -1, cfg, phys, qc, aux, buf)
    aux[A_NIS], aux[A_NNIS] = nis, nnis      # the window's innovations count once


@njit(cache=True)
def run_batch(x0, P0, Z, U, UL, cfg, phys, qc, aux, buf, rec):
    """Run the filter over whole recordings (offline replay).

    ``Z`` (n, 4) measurements at t(k) (NaN rows: sample missing, predict only), ``U`` (n, 2)
    commands in effect from t(k) to t(k+1), ``UL`` (n, 5) update-law inputs. Returns the
    posterior states (n, 7), their covariance diagonals (n, 7), innovations (n, 5), the
    Kw/Dw covariance (n,), the contact flags (n,), the count of wall (re)starts so far
    (n,: contacts found, changes detected) and the earlier periods each sample's readings
    repeat bit for bit (n,: ``_repeats``). ``aux``, ``buf`` and ``rec`` (``new_aux``,
    ``new_history``, ``new_record``) are updated in place.
    """
    n = Z.shape[0]
    x = x0.copy()
    P = P0.copy()
    X = np.empty((n, N_STATES))
    Pd = np.empty((n, N_STATES))
    Y = np.empty((n, 5))
    S = np.empty((n, 5))
    Cw = np.empty(n)
    contact = np.empty(n)
    starts = np.empty(n)
    repeats = np.empty(n)
    y = np.empty(5)
    s = np.empty(5)
    xp = np.empty(N_STATES)
    Pp = np.empty((N_STATES, N_STATES))
    for kk in range(n):
        contact[kk] = aux[A_CONTACT]
        ekf_step(x, P, Z[kk], U[kk], UL[kk], cfg, phys, qc, aux, buf, rec, y, s, xp, Pp)
        X[kk] = xp
        for i in range(N_STATES):
            Pd[kk, i] = Pp[i, i]
        Cw[kk] = Pp[IKW, IDW]
        Y[kk] = y
        S[kk] = s
        starts[kk] = aux[A_CONTACTS]
        repeats[kk] = _last_repeats(aux, rec)
    return X, Pd, Y, S, Cw, contact, starts, repeats


class Estimator:
    """Streaming estimator for the live node: the same kernels as ``run_batch``.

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
        self.aux = new_aux(found=self.config.wall_rest_std == 0.0)
        self.buf = new_history(self.rig)
        self.rec = new_record(self.rig)
        self.y = np.full(5, np.nan)
        self.s = np.full(5, np.nan)
        self.samples = 0

    @property
    def initialised(self) -> bool:
        return self.x is not None

    def step(self, z: np.ndarray, u: np.ndarray, ul: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """One sample. ``z = [r, q1, q2, r_dot_svf]`` (NaN: missing) -> (x, P) at t(k)."""
        z = np.asarray(z, dtype=np.float64)
        if self.x is None:
            if np.isnan(z[:3]).any():
                raise ValueError('the first sample must contain r, q1 and q2')
            self.x, self.P = initial_state(z, self.rig, self.config)
        x, P = np.empty(N_STATES), np.empty((N_STATES, N_STATES))
        ekf_step(self.x, self.P, z, np.asarray(u, dtype=np.float64),
                 np.asarray(ul, dtype=np.float64), self.cfg, self.phys, self.qc, self.aux,
                 self.buf, self.rec, self.y, self.s, x, P)
        self.samples += 1
        return x, P

    def predict(self, u: np.ndarray, ul: np.ndarray) -> None:
        """Predict only (a missing sample: recorded as one, as the replay does)."""
        self.step(np.full(4, np.nan), u, ul)
        self.samples -= 1

    @property
    def contact(self) -> bool:
        return bool(self.aux[A_CONTACT])

    @property
    def wall_starts(self) -> int:
        """Walls learnt afresh so far: contacts found in the data and changes detected."""
        return int(self.aux[A_CONTACTS])

    @property
    def wall_changes(self) -> int:
        """Wall changes detected in contact so far."""
        return int(self.aux[A_CHANGES])

    @property
    def periods_repeated(self) -> int:
        """The earlier periods the last sample's readings repeat bit for bit (``_repeats``:
        the wall's interval counts them once)."""
        return int(_last_repeats(self.aux, self.rec))

    @property
    def torque_noise(self) -> float:
        """The torque noise in use [Nm/sqrt(Hz)] (``torque_noise_in_use``)."""
        return torque_noise_in_use(self.config, self.aux)

    @property
    def nis_mean(self) -> float:
        """Mean normalised innovation squared per scalar measurement (1 when consistent)."""
        return self.aux[A_NIS] / self.aux[A_NNIS] if self.aux[A_NNIS] else math.nan
