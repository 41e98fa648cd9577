"""The estimator's tuning (``EstimatorConfig``) and how it and the rig file become the
kernels' arrays: the configuration vector, the process noise, the initial state, the
memory, the detector's window and the sample record."""
from __future__ import annotations

from dataclasses import dataclass, fields, replace
import math

import numpy as np

from vss_ros.estimator.contact import DETECT_WINDOW
from vss_ros.estimator.layout import Cfg, Mem, N_CFG, N_MEM, N_REC, N_STATES, State
from vss_ros.estimator.rerun import RELIN_SPAN
from vss_ros.estimator.restart import FRESH_RATE_STD
from vss_ros.model import spring_deflection, zero_deflection_stiffness
from vss_ros.rig import Rig
from vss_ros.svf import group_delay, SvfConfig

QUANT_CAP_RATE = 200.0  # [Hz] ``quantisation_max_inflation`` counts samples of this rate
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
    spring_saturation_stop_stiffness: float = 5000.0  # stiffness of the bottomed-out spring [Nm/rad]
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
                                    # innovations say it is more (``learn_torque_noise``);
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
            raise ConfigError(f'hunt_crossley_exponent must be within 1..2, got {self.hunt_crossley_exponent}')

    def replace(self, **changes) -> EstimatorConfig:
        return replace(self, **changes)


def kernel_config(rig: Rig, cfg: EstimatorConfig, svf: SvfConfig | None = None) -> np.ndarray:
    """Pack rig and tuning into the kernels' configuration vector; ``svf``: the filter
    behind the update-law inputs (its delay matters to the contact and change detectors)."""
    svf = svf or SvfConfig()
    c = np.zeros(N_CFG)
    c[Cfg.TS] = rig.ts
    c[Cfg.SUBSTEPS] = cfg.n_substeps
    c[Cfg.BELT] = 1.0 if cfg.belt_anticipation else 0.0
    c[Cfg.ALPHA_K] = cfg.alpha_k
    c[Cfg.ALPHA_D] = cfg.alpha_d
    c[Cfg.R_STEP] = rig.r_resolution
    c[Cfg.Q1_STEP] = rig.q1_resolution
    c[Cfg.Q2_STEP] = rig.q2_resolution
    c[Cfg.QUANT_AWARE] = 1.0 if cfg.quantisation_aware else 0.0
    # the cap is a time: as many samples of the report's rate (QUANT_CAP_RATE), so the same
    # recording sampled faster is not read as one whose errors persist for less time
    c[Cfg.QUANT_MAX] = cfg.quantisation_max_inflation * max(1.0, rig.sample_rate / QUANT_CAP_RATE)
    c[Cfg.R_DOT_NOISE] = cfg.svf_velocity_noise
    c[Cfg.USE_KVSA] = 1.0 if cfg.use_kvsa_measurement else 0.0
    c[Cfg.SCHEDULE_TAU] = cfg.schedule_tau
    c[Cfg.ALPHA_BOOST] = cfg.alpha_boost
    c[Cfg.Q_BOOST] = cfg.q_boost
    c[Cfg.KVSA_FLOOR] = 1e-3
    c[Cfg.INSTRUMENT] = 1.0 if cfg.ul_instrument else 0.0
    c[Cfg.PLAY] = cfg.backlash_width
    c[Cfg.FRICTION] = cfg.coulomb_friction_torque
    c[Cfg.BELT_DAMPING] = cfg.belt_damping
    c[Cfg.SPRING_LIMIT] = cfg.spring_saturation_limit
    c[Cfg.STOP_STIFFNESS] = cfg.spring_saturation_stop_stiffness
    c[Cfg.EXPONENT] = cfg.hunt_crossley_exponent
    c[Cfg.WALL_REST_STD] = cfg.wall_rest_std
    c[Cfg.CONTACT_K] = cfg.contact_threshold
    c[Cfg.CONTACT_MIN] = cfg.contact_torque_min
    c[Cfg.RELEARN_AFTER] = cfg.relearn_after
    c[Cfg.KW0_STD] = cfg.kw0_std
    c[Cfg.DW0_STD] = cfg.dw0_std
    c[Cfg.WALL_REST] = rig.wall_rest
    c[Cfg.UNILATERAL] = 1.0 if cfg.unilateral_wall else 0.0
    c[Cfg.SVF_DELAY] = group_delay(svf.wn, svf.a)
    c[Cfg.CHANGE_Z] = cfg.change_threshold
    c[Cfg.CHANGE_TIME] = cfg.change_time
    c[Cfg.CHANGE_WARMUP] = cfg.change_warmup
    c[Cfg.CHANGE_FLOOR] = cfg.change_floor
    c[Cfg.KW0] = cfg.kw0
    c[Cfg.DW0] = cfg.dw0
    c[Cfg.FADE_NIS] = cfg.fading_nis
    c[Cfg.FADE_TIME] = cfg.fading_time
    c[Cfg.TN_LEARN_TIME] = cfg.torque_noise_learn_time
    c[Cfg.REPEAT_EVERY] = max(1.0, round(REPEAT_SEARCH / rig.ts))
    # the drives' lag (``drive``, ``ekf_predict``): its time constant and the velocity
    # error's decay over one sample (0: no lag)
    tau = rig.drive_time_constant
    c[Cfg.DRIVE_TAU] = tau
    c[Cfg.DRIVE_DECAY] = math.exp(-rig.ts / tau) if tau > 0.0 else 0.0
    return c


def torque_noise_in_use(cfg: EstimatorConfig, mem: np.ndarray) -> float:
    """The torque noise [Nm/sqrt(Hz)] the filter runs with: ``torque_noise``, raised where
    the output innovations said it is more (``learn_torque_noise``)."""
    return cfg.torque_noise * math.exp(0.5 * mem[Mem.LOG_TN])


def new_memory(found: bool = False) -> np.ndarray:
    """The kernels' bookkeeping vector; ``found``: the wall is taken as in touch already."""
    mem = np.zeros(N_MEM)
    mem[Mem.FOUND] = 1.0 if found else 0.0
    mem[Mem.Q1_CELL] = math.nan
    mem[Mem.PASS] = -1.0
    return mem


def new_history(rig: Rig) -> np.ndarray:
    """The contact detector's ring buffer of (r [rad], T_w [Nm], r_dot [rad/s]) (SVF)."""
    return np.zeros((max(8, int(round(DETECT_WINDOW * rig.sample_rate))), 3))


def new_record(rig: Rig) -> np.ndarray:
    """The filter's record of its last samples (inputs and priors), RELIN_SPAN s of them (and
    at least the contact detector's window and a little more): a contact found in the data
    re-runs the filter from the sample the contact began, with the wall in the model, and
    again once its Kw is known (``relinearise``)."""
    n = max(new_history(rig).shape[0] + 16, int(math.ceil(RELIN_SPAN * rig.sample_rate)))
    return np.zeros((n, N_REC))


def process_noise(cfg: EstimatorConfig, rig: Rig) -> np.ndarray:
    """Continuous process-noise spectral densities, diagonal (units^2 per s)."""
    q = np.zeros(N_STATES)
    q[State.R] = 0.0
    q[State.R_DOT] = (cfg.torque_noise / rig.output_inertia) ** 2
    q[State.Q1] = (cfg.q_velocity_noise * 0.01) ** 2
    q[State.Q2] = cfg.q_velocity_noise ** 2
    q[State.KVSA] = cfg.kvsa_noise ** 2
    q[State.KW] = cfg.kw_noise ** 2
    q[State.DW] = cfg.dw_noise ** 2
    q[State.WALL_REST] = cfg.wall_rest_noise ** 2 if cfg.wall_rest_std > 0.0 else 0.0
    return q


def initial_state(z: np.ndarray, rig: Rig, cfg: EstimatorConfig) -> tuple[np.ndarray, np.ndarray]:
    """(x0, P0) from the first measurement ``z = [r, q1, q2, ...]``."""
    x = np.zeros(N_STATES)
    x[State.R], x[State.Q1], x[State.Q2] = z[0], z[1], z[2]
    # as the measurement reads it (ekf_update): at the spring's own deflection
    k0 = zero_deflection_stiffness(z[1], rig.spring_stiffness, rig.pivot_travel)
    x[State.KVSA] = k0 * math.cos(2.0 * spring_deflection(z[2] - z[0], k0, rig.belt_stiffness,
                                                  cfg.belt_anticipation))
    x[State.KW], x[State.DW] = cfg.kw0, cfg.dw0
    x[State.WALL_REST] = rig.wall_rest
    p = np.array([rig.r_resolution ** 2, FRESH_RATE_STD ** 2, rig.q1_resolution ** 2,
                  rig.q2_resolution ** 2, (0.1 * x[State.KVSA] + 1.0) ** 2,
                  cfg.kw0_std ** 2, cfg.dw0_std ** 2, cfg.wall_rest_std ** 2,
                  rig.q1_resolution ** 2 / 12.0])
    return x, np.diag(p)
