"""The estimator's tuning (``EstimatorConfig``) and how it and the rig file become the
kernels' arrays: the configuration vector, the process noise, the initial state, the
memory, the detector's window and the sample record."""
from __future__ import annotations

from dataclasses import dataclass, replace
import math

import numpy as np

from vss_ros.estimator.contact import DETECT_WINDOW
from vss_ros.estimator.layout import Cfg, Mem, N_CFG, N_MEM_ALL, N_REC, N_STATES, State
from vss_ros.estimator.rerun import RELIN_SPAN
from vss_ros.estimator.restart import FRESH_RATE_STD
from vss_ros.model import spring_deflection, zero_deflection_stiffness
from vss_ros.rig import Rig
from vss_ros.svf import group_delay, SvfConfig
from vss_ros.tunable import tunable, tunables_of, validate

QUANT_CAP_RATE = 200.0  # [Hz] ``quantisation_max_inflation`` counts samples of this rate
REPEAT_SEARCH = 0.25    # [s] between searches for it


class ConfigError(ValueError):
    """An estimator setting out of its range."""


@dataclass(frozen=True)
class EstimatorConfig:
    """Tuning of the estimator, each setting declared once (``vss_ros.tunable``); every one
    is a ROS parameter of the estimator node, live-tunable, and a flag of ``vss replay``.
    Noise values are standard deviations of continuous white noise (per sqrt(s))."""

    belt_anticipation: bool = tunable(
        True, '-', None, None, 'use Kvsa_eff = Kvsa Kb / (Kvsa + Kb) (the belt in series)',
        slot=Cfg.BELT)
    alpha_k: float = tunable(0.0, '1/(Nm s^2)', 0.0, 1e7, 'update-law gain for Kw',
                             off='the update law off', slot=Cfg.ALPHA_K)
    alpha_d: float = tunable(0.0, '1/Nm', 0.0, 1e7, 'update-law gain for Dw',
                             off='the update law off', slot=Cfg.ALPHA_D)
    ul_instrument: bool = tunable(
        True, '-', None, None,
        'instrumental-variable update law: regress on q2 rates, not the noisy r rates',
        slot=Cfg.INSTRUMENT)
    n_substeps: int = tunable(8, '-', 1, 64,
                              'output-dynamics sub-steps per sample (Stoermer-Verlet)',
                              integer=True, slot=Cfg.SUBSTEPS)
    torque_noise: float = tunable(0.002, 'Nm/sqrt(Hz)', 0.0, 10.0,
                                  'unmodelled output torque (process noise), the least')
    q_velocity_noise: float = tunable(2e-3, 'rad/s/sqrt(Hz)', 0.0, 10.0,
                                      'drive velocity error (q1: a hundredth of it, m/s)')
    kvsa_noise: float = tunable(5.0, 'Nm/rad/sqrt(s)', 0.0, 1e4, 'Kvsa random walk')
    kw_noise: float = tunable(0.5, 'N/m/sqrt(s)', 0.0, 1e5,
                              'Kw random walk (how fast Kw may change)')
    dw_noise: float = tunable(0.05, 'N s/m/sqrt(s)', 0.0, 1e4, 'Dw random walk')
    svf_velocity_noise: float = tunable(
        0.0, 'rad/s', 0.0, 1e3, 'std of the SVF r_dot read as a measurement',
        off='not read (its delay biases Dw)')
    use_kvsa_measurement: bool = tunable(True, '-', None, None,
                                         'correct Kvsa with Kvsa(q1, q2, r) of the encoders',
                                         slot=Cfg.USE_KVSA)
    quantisation_aware: bool = tunable(
        True, '-', None, None,
        'inflate the output-encoder variance by the samples a quantisation error persists',
        slot=Cfg.QUANT_AWARE)
    quantisation_max_inflation: float = tunable(
        200.0, '-', 1.0, 1e4,
        'cap of that inflation, in samples at 200 Hz (at a faster rate the same time)')
    schedule_tau: float = tunable(2.0, 's', 0.01, 1e4,
                                  'decay time of the alpha and Q boosts in contact',
                                  slot=Cfg.SCHEDULE_TAU)
    alpha_boost: float = tunable(1.0, '-', 1.0, 1e4, 'alpha multiplier at first contact',
                                 slot=Cfg.ALPHA_BOOST)
    q_boost: float = tunable(100.0, '-', 1.0, 1e6,
                             'Kw/Dw process-noise multiplier at first contact',
                             slot=Cfg.Q_BOOST)
    backlash_width: float = tunable(0.0, 'rad', 0.0, 0.5,
                                    'extended model: play between motor 2 and the lever',
                                    slot=Cfg.PLAY)
    coulomb_friction_torque: float = tunable(0.0, 'Nm', 0.0, 100.0,
                                             'extended model: dry friction at the output',
                                             slot=Cfg.FRICTION)
    belt_damping: float = tunable(0.0, 'Nms/rad', 0.0, 1e4,
                                  'extended model: damping parallel to the belt',
                                  slot=Cfg.BELT_DAMPING)
    spring_saturation_limit: float = tunable(
        0.0, 'rad', 0.0, 1.0, 'extended model: the spring bottoms out beyond this deflection',
        off='never')
    spring_saturation_stop_stiffness: float = tunable(
        5000.0, 'Nm/rad', 0.0, 1e6, 'extended model: bottomed-out spring stiffness',
        slot=Cfg.STOP_STIFFNESS)
    hunt_crossley_exponent: float = tunable(1.0, '-', 1.0, 2.0,
                                            'extended model: Hunt-Crossley exponent '
                                            '(1: Kelvin-Voigt)', slot=Cfg.EXPONENT)
    sensor_delay: float = tunable(
        0.0, 's', 0.0, 1.0,
        'extended model: output encoder lag (offline alignment only; the node needs 0)')
    kw0: float = tunable(0.0, 'N/m', 0.0, 1e6, 'initial Kw (no prior knowledge: 0)',
                         slot=Cfg.KW0)
    dw0: float = tunable(0.0, 'N s/m', 0.0, 1e5, 'initial Dw', slot=Cfg.DW0)
    kw0_std: float = tunable(3000.0, 'N/m', 1e-9, 1e7,
                             'initial Kw standard deviation (tiny: Kw given)', slot=Cfg.KW0_STD)
    dw0_std: float = tunable(50.0, 'N s/m', 1e-9, 1e6,
                             'initial Dw standard deviation (tiny: Dw given)', slot=Cfg.DW0_STD)
    wall_rest_std: float = tunable(
        0.0, 'm', 0.0, 0.1,
        "width of the rig file's wall_rest as a prior: > 0 estimates where the wall is "
        '(found in the data at each contact)',
        off="the rig file's place, tested on the data: learnt within its rig.wall_rest_std "
            'once they reject it',
        slot=Cfg.WALL_REST_STD)
    wall_rest_noise: float = tunable(
        1e-3, 'm/sqrt(s)', 0.0, 0.1,
        'random walk of the wall place just after a contact (decays over 1 s in contact)')
    contact_threshold: float = tunable(
        6.0, '-', 1.0, 1e3,
        'contact (or a gone wall back) when the wall torque exceeds this many free-motion '
        'RMS on top of the frozen quantisation error of a lever at rest', slot=Cfg.CONTACT_K)
    contact_torque_min: float = tunable(0.05, 'Nm', 0.0, 100.0, '... and this torque',
                                        slot=Cfg.CONTACT_MIN)
    relearn_after: float = tunable(
        0.5, 's', 0.0, 1e4,
        'out of contact this long: the contact detector watches for a wall nearer than the '
        'known one; in contact with no wall seen this long: the wall is gone',
        slot=Cfg.RELEARN_AFTER)
    unilateral_wall: bool = tunable(True, '-', None, None,
                                    'the wall force is clipped at zero (a string only pulls)',
                                    slot=Cfg.UNILATERAL)
    change_threshold: float = tunable(
        4.0, '-', 1.0, 1e3, 'the wall torque residual within this many of its RMS is its noise '
        '(the absence test) ...',
        slot=Cfg.CHANGE_Z)
    change_floor: float = tunable(0.003, '-', 0.0, 1.0,
                                  '... an RMS of at least this share of the wall torque',
                                  slot=Cfg.CHANGE_FLOOR)
    change_warmup: float = tunable(2.0, 's', 0.0, 1e3,
                                   'in contact after a (re)start before the RMS is learnt',
                                   slot=Cfg.CHANGE_WARMUP)
    change_rate: float = tunable(
        0.01, '1/s', 0.0, 1e3,
        'wall change: prior rate of a jump in Kw, Dw in contact (the change bank weighs the '
        'data against it)', off='never', slot=Cfg.CHANGE_RATE)
    torque_noise_learn_time: float = tunable(
        1.0, 's', 0.0, 1e4,
        'torque_noise raised over this time where the output innovations say it is more '
        '(never lowered below it)', off='torque_noise as given', slot=Cfg.TN_LEARN_TIME)
    disruption_gap: float = tunable(
        0.1, 's', 0.01, 1e4,
        'a gap in the samples longer than this is a disruption (a watchdog trip, a re-home): '
        'the kinematic states and the SVF restart from the sample after it, the wall is kept')

    def __post_init__(self) -> None:
        validate(self, ConfigError)

    def replace(self, **changes) -> EstimatorConfig:
        return replace(self, **changes)


TUNABLES = tunables_of(EstimatorConfig)



def kernel_config(rig: Rig, cfg: EstimatorConfig, svf: SvfConfig | None = None) -> np.ndarray:
    """Pack rig and tuning into the kernels' configuration vector (``layout.Cfg``);
    ``svf``: the filter behind the update-law inputs (its delay matters to the contact and
    change detectors). Settings with a ``slot`` go in as they are (bools as 1 or 0)."""
    svf = svf or SvfConfig()
    c = np.zeros(N_CFG)
    for t in TUNABLES:
        if t.slot is not None:
            c[t.slot] = float(getattr(cfg, t.name))
    c[Cfg.TS] = rig.ts
    c[Cfg.R_STEP] = rig.r_resolution
    c[Cfg.Q1_STEP] = rig.q1_resolution
    c[Cfg.Q2_STEP] = rig.q2_resolution
    # the cap is a time: as many samples of the report's rate (QUANT_CAP_RATE), so the same
    # recording sampled faster is not read as one whose errors persist for less time
    c[Cfg.QUANT_MAX] = cfg.quantisation_max_inflation * max(1.0, rig.sample_rate
                                                           / QUANT_CAP_RATE)
    c[Cfg.R_DOT_NOISE] = cfg.svf_velocity_noise or math.inf
    c[Cfg.KVSA_FLOOR] = 1e-3
    c[Cfg.SPRING_LIMIT] = cfg.spring_saturation_limit or math.inf
    c[Cfg.WALL_REST] = rig.wall_rest
    c[Cfg.SVF_DELAY] = group_delay(svf.wn, svf.a)
    c[Cfg.REPEAT_EVERY] = max(1.0, round(REPEAT_SEARCH / rig.ts))
    # the drives' lag (``dynamics.drive``): its time constant and the velocity error's
    # decay over one sample (0: no lag)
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
    mem = np.zeros(N_MEM_ALL)
    mem[Mem.FOUND] = 1.0 if found else 0.0
    mem[Mem.Q1_CELL] = math.nan
    mem[Mem.PASS] = -1.0
    mem[Mem.GLR_ODDS] = -math.inf
    mem[Mem.GLR_BEST] = -1.0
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
    # as the measurement reads it (update.ekf_update): at the spring's own deflection
    k0 = zero_deflection_stiffness(z[1], rig.spring_stiffness, rig.pivot_travel)
    x[State.KVSA] = k0 * math.cos(2.0 * spring_deflection(z[2] - z[0], k0, rig.belt_stiffness,
                                                          cfg.belt_anticipation))
    x[State.KW], x[State.DW] = cfg.kw0, cfg.dw0
    x[State.WALL_REST] = rig.wall_rest
    p = np.zeros(N_STATES)
    p[State.R] = rig.r_resolution ** 2
    p[State.R_DOT] = FRESH_RATE_STD ** 2
    p[State.Q1] = rig.q1_resolution ** 2
    p[State.Q2] = rig.q2_resolution ** 2
    p[State.KVSA] = (0.1 * x[State.KVSA] + 1.0) ** 2
    p[State.KW] = cfg.kw0_std ** 2
    p[State.DW] = cfg.dw0_std ** 2
    p[State.WALL_REST] = cfg.wall_rest_std ** 2
    p[State.Q1_ERROR] = rig.q1_resolution ** 2 / 12.0
    return x, np.diag(p)
