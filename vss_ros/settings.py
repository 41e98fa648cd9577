"""Estimator and SVF settings as ROS 2 parameters: one table for the node and the tools.

``PARAMETERS`` names every tunable with its unit, range and description; the estimator
node declares exactly these (with descriptors and ranges) and the offline tools read the
same names from a parameter file, so a tuning found live replays offline unchanged.
"""
from __future__ import annotations

from dataclasses import dataclass, fields
import math
from pathlib import Path

import yaml

from vss_ros.ekf import EstimatorConfig
from vss_ros.svf import SvfConfig


@dataclass(frozen=True)
class Param:
    name: str
    unit: str
    low: float | None
    high: float | None
    description: str
    integer: bool = False


PARAMETERS = (
    Param('alpha_k', '1/(Nm s^2)', 0.0, 1e7, 'update-law gain for Kw; 0 disables it'),
    Param('alpha_d', '1/(Nm)', 0.0, 1e7, 'update-law gain for Dw; 0 disables it'),
    Param('ul_instrument', '-', None, None,
          'instrumental-variable update law: regress on q2 rates, not the noisy r rates'),
    Param('belt_anticipation', '-', None, None, 'use Kvsa_eff = Kvsa Kb / (Kvsa + Kb)'),
    Param('n_substeps', '-', 1, 64, 'output-dynamics sub-steps per sample (Stoermer-Verlet)',
          integer=True),
    Param('torque_noise', 'Nm/sqrt(Hz)', 0.0, 10.0, 'unmodelled output torque (process noise)'),
    Param('q_velocity_noise', 'rad/s/sqrt(Hz)', 0.0, 10.0, 'drive velocity error'),
    Param('kvsa_noise', 'Nm/rad/sqrt(s)', 0.0, 1e4, 'Kvsa random walk'),
    Param('kw_noise', 'N/m/sqrt(s)', 0.0, 1e5, 'Kw random walk (how fast Kw may change)'),
    Param('dw_noise', 'N s/m/sqrt(s)', 0.0, 1e4, 'Dw random walk'),
    Param('svf_velocity_noise', 'rad/s', 0.0, 1e3,
          'std of the SVF r_dot measurement; 0 leaves it unused (its delay biases Dw)'),
    Param('use_kvsa_measurement', '-', None, None, 'correct Kvsa with Kvsa(q1, q2, r)'),
    Param('quantisation_aware', '-', None, None,
          'inflate the output-encoder variance by the samples a quantisation error persists'),
    Param('quantisation_max_inflation', '-', 1.0, 1e4,
          'cap of that inflation, in samples at 200 Hz (at a faster rate the same time)'),
    Param('schedule_tau', 's', 0.01, 1e4, 'decay time of the alpha and Q boosts in contact'),
    Param('alpha_boost', '-', 1.0, 1e4, 'alpha multiplier at first contact'),
    Param('q_boost', '-', 1.0, 1e6, 'Kw/Dw process-noise multiplier at first contact'),
    Param('backlash_width', 'rad', 0.0, 0.5, 'extended model: backlash width'),
    Param('coulomb_friction_torque', 'Nm', 0.0, 100.0, 'extended model: output dry friction'),
    Param('belt_damping', 'Nms/rad', 0.0, 1e4, 'extended model: damping parallel to the belt'),
    Param('spring_saturation_limit', 'rad', 0.0, 1.0,
          'extended model: spring bottoms out beyond this deflection; 0: never'),
    Param('spring_saturation_stop_stiffness', 'Nm/rad', 0.0, 1e6,
          'extended model: bottomed-out stiffness'),
    Param('hunt_crossley_exponent', '-', 1.0, 2.0, 'extended model: Hunt-Crossley exponent'),
    Param('sensor_delay', 's', 0.0, 1.0,
          'extended model: output encoder lag (offline alignment only; the node needs 0)'),
    Param('kw0', 'N/m', 0.0, 1e6, 'initial Kw'),
    Param('dw0', 'N s/m', 0.0, 1e5, 'initial Dw'),
    Param('kw0_std', 'N/m', 1e-3, 1e7, 'initial Kw standard deviation'),
    Param('dw0_std', 'N s/m', 1e-3, 1e6, 'initial Dw standard deviation'),
    Param('wall_rest_std', 'm', 0.0, 0.1,
          "width of the rig file's wall_rest as a prior: > 0 estimates where the wall is "
          '(found in the data at each contact); 0 takes the rig file as exact'),
    Param('wall_rest_noise', 'm/sqrt(s)', 0.0, 0.1,
          'random walk of the wall position just after a contact (decays: schedule_tau)'),
    Param('contact_threshold', '-', 1.0, 1e3,
          'contact (or a gone wall back) when the wall torque exceeds this many '
          'free-motion RMS on top of the frozen quantisation error of a lever at rest'),
    Param('contact_torque_min', 'Nm', 0.0, 100.0, '... and this torque'),
    Param('relearn_after', 's', 0.0, 1e4,
          'out of contact this long: the contact detector watches for a wall nearer than '
          'the known one; in contact with no wall seen this long: the wall is gone'),
    Param('unilateral_wall', '-', None, None,
          'the wall force is clipped at zero (a spring on a string only pulls)'),
    Param('change_threshold', '-', 1.0, 1e3,
          'wall change: the torque residual beyond this many of its RMS ...'),
    Param('change_floor', '-', 0.0, 1.0, '... an RMS of at least this share of the wall torque'),
    Param('change_time', 's', 0.0, 1e3, '... on one side this long (0: never)'),
    Param('change_warmup', 's', 0.0, 1e3, 'in contact after a (re)start before the RMS is learnt'),
    Param('fading_nis', '-', 1.0, 1e6, 'fading: output innovations mean NIS above this ...'),
    Param('fading_time', 's', 0.0, 10.0, '... over this time constant widens Kw, Dw; 0: never'),
    Param('torque_noise_learn_time', 's', 0.0, 1e4,
          'torque_noise raised over this time where the output innovations say it is more '
          '(never lowered below it); 0: torque_noise as given'),
    Param('wn', 'rad/s', 1.0, 1e4, 'SVF bandwidth Wn'),
    Param('svf_damping', '-', 0.05, 5.0, 'SVF damping ratio a'),
)
BY_NAME = {p.name: p for p in PARAMETERS}


def defaults() -> dict:
    cfg, svf = EstimatorConfig(), SvfConfig()
    d = {f.name: getattr(cfg, f.name) for f in fields(cfg)}
    d['svf_velocity_noise'] = 0.0 if math.isinf(cfg.svf_velocity_noise) \
        else cfg.svf_velocity_noise
    d['spring_saturation_limit'] = 0.0 if math.isinf(cfg.spring_saturation_limit) \
        else cfg.spring_saturation_limit
    d['wn'] = svf.wn
    d['svf_damping'] = svf.a
    return d


def check(name: str, value) -> str | None:
    """Why ``value`` is not acceptable for parameter ``name`` (None if it is)."""
    p = BY_NAME.get(name)
    if p is None:
        return f'unknown parameter {name!r}'
    if p.low is None:
        return None if isinstance(value, bool) else f'{name} must be a bool, got {value!r}'
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        return f'{name} must be a number [{p.unit}], got {value!r}'
    if p.integer and int(value) != value:
        return f'{name} must be an integer, got {value!r}'
    if not math.isfinite(value):
        return f'{name} must be finite, got {value!r}'
    if not p.low <= value <= p.high:
        return f'{name} = {value} is outside {p.low} .. {p.high} {p.unit}'
    return None


def to_configs(values: dict) -> tuple[EstimatorConfig, SvfConfig]:
    """Build the configs from parameter values (missing names take defaults)."""
    d = defaults()
    d.update(values)
    for name, value in d.items():
        reason = check(name, value)
        if reason:
            raise ValueError(reason)
    kw = {f.name: d[f.name] for f in fields(EstimatorConfig)}
    kw['n_substeps'] = int(kw['n_substeps'])
    if kw['svf_velocity_noise'] == 0.0:
        kw['svf_velocity_noise'] = math.inf
    if kw['spring_saturation_limit'] == 0.0:
        kw['spring_saturation_limit'] = math.inf
    return EstimatorConfig(**kw), SvfConfig(wn=float(d['wn']), a=float(d['svf_damping']))


def load_estimator_settings(path: str | Path) -> tuple[EstimatorConfig, SvfConfig]:
    """Read the estimator's parameters from a ROS 2 parameter file (any node section)."""
    doc = yaml.safe_load(Path(path).read_text()) or {}
    values = {}
    for section in doc.values():
        if isinstance(section, dict) and 'ros__parameters' in section:
            values.update({k: v for k, v in (section['ros__parameters'] or {}).items()
                           if k in BY_NAME})
    return to_configs(values)
