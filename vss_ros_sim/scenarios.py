"""The report's scenarios as runnable definitions, with the report's figures.

``run(scenario, seed)`` simulates the rig, runs the estimator and returns the numbers that
``benchmarks/accuracy.py`` tabulates and the tests bound.
"""
from __future__ import annotations

from dataclasses import dataclass, field
import math

import numpy as np

from vss_ros.effects import Effects
from vss_ros.estimator import EstimatorConfig, State
from vss_ros.pipeline import estimate, Z95
from vss_ros.profiles import Profile
from vss_ros.rig import load_rig, Rig
from vss_ros.svf import SvfConfig
from vss_ros_sim.plant import simulate, Wall

PARASITIC = Effects(belt_damping=0.05, frame_damping=0.005)


def ideal_rig(rate: float = 400.0) -> Rig:
    """No quantisation worth the name, a rigid belt, no drive lag (report 6.1)."""
    return load_rig().replace(output_encoder_bits=24, q1_resolution=1e-10,
                              q2_resolution=1e-10, sample_rate=rate, belt_stiffness=1e9)


def encoder_rig(bits: int, rate: float) -> Rig:
    return load_rig().replace(output_encoder_bits=bits, sample_rate=rate)


@dataclass(frozen=True)
class Scenario:
    name: str
    rig: Rig
    kvsa: float = 400.0
    kw: float = 1000.0
    dw: float = 2.0
    effects: Effects = field(default_factory=Effects)
    config: EstimatorConfig = field(default_factory=EstimatorConfig)
    svf: SvfConfig = field(default_factory=SvfConfig)
    duration: float = 60.0
    report: str = ''
    target: str = ''


def scenarios() -> list[Scenario]:
    r10 = encoder_rig(10, 200.0)
    r14 = encoder_rig(14, 400.0)
    ul = EstimatorConfig(alpha_k=300.0, alpha_d=300.0)
    out = [
        Scenario('ideal 400 Hz, Kw 1000', ideal_rig(), report='Kw ~0.5 %',
                 target='Kw RMS <= 0.1 %'),
        Scenario('ideal 400 Hz, Kw 200', ideal_rig(), kw=200.0, report='Kw < 0.5 %',
                 target='Kw RMS <= 0.1 %'),
        Scenario('ideal 400 Hz, Kw 1000, EKF + UL', ideal_rig(), config=ul,
                 report='Kw ~0.5 %, Dw up to 15 % off', target='Kw RMS <= 0.1 %'),
    ]
    for kv in (200.0, 400.0, 800.0):
        out.append(Scenario(f'10 bit 200 Hz, belt+parasitic, Kvsa {kv:g}', r10, kvsa=kv,
                            effects=PARASITIC,
                            report='-1 .. +3.5 % (Kvsa 400); within 3 %',
                            target='Kw RMS <= 0.5 %'))
    out += [
        Scenario('10 bit 200 Hz, Kw 200', r10, kw=200.0, effects=PARASITIC,
                 report='2.5 % (ref. filter)', target='Kw RMS <= 0.5 %'),
        Scenario('10 bit 200 Hz, Kvsa 400, EKF + UL', r10, effects=PARASITIC, config=ul,
                 report='~1 %', target='Kw RMS <= 0.5 %'),
        Scenario('10 bit 200 Hz, no belt anticipation', r10, effects=PARASITIC,
                 config=EstimatorConfig(belt_anticipation=False),
                 report='factor (Kvsa+Kb)/Kb too high', target='shows +45 %'),
        Scenario('10 bit 200 Hz, Dw 2', r10, report='no correct Dw',
                 target='says not identifiable'),
        Scenario('14 bit 400 Hz, Dw 2', r14, report='good', target='Dw <= 5 %'),
        Scenario('14 bit 400 Hz, Dw 50', r14, dw=50.0, report='2 % (ref. filter)',
                 target='Dw <= 5 %'),
        Scenario('14 bit 400 Hz, Dw 500', r14, dw=500.0, report='~490 (with parasitic)',
                 target='Dw <= 5 %'),
        Scenario('14 bit 400 Hz, Dw 500, parasitic', r14, dw=500.0, effects=PARASITIC,
                 report='~490', target='shows the bias'),
    ]
    return out


@dataclass
class Outcome:
    """Numbers of one scenario run (errors are fractions; times in s)."""

    kw_rms: float           # RMS of (Kw_hat - Kw)/Kw after convergence (t > 20 s)
    kw_final: float
    kw_low: float
    kw_high: float
    dw_final: float
    dw_low: float
    dw_high: float
    dw_mean: float          # mean Dw estimate after convergence
    t_within_2pct: float    # from first contact until Kw stays within 2 %
    nees_kw: float          # (Kw_hat - Kw)^2 / var at the end
    nees_dw: float


def time_to_2pc(t: np.ndarray, kw: np.ndarray, truth: float, t0: float, ts: float) -> float:
    """Time [s] from ``t0`` until Kw stays within 2 % of ``truth`` (the samples given, at
    ``ts`` [s] apart)."""
    bad = np.flatnonzero(np.abs(kw - truth) > 0.02 * truth)
    return (t[bad[-1]] + ts - t0) if bad.size else 0.0


def coverage(x: np.ndarray, var: np.ndarray, truth: float | np.ndarray) -> float:
    """Share of the estimates ``x`` whose 95 % interval (variances ``var``) holds
    ``truth`` (one value, or one per estimate)."""
    return float(np.mean(np.abs(x - truth) <= Z95 * np.sqrt(var)))


def run(sc: Scenario, seed: int = 0) -> Outcome:
    """Simulate and estimate one scenario; ``seed`` varies the motion (0: the report's sine)."""
    if seed == 0:
        profile = Profile()
    else:
        rng = np.random.default_rng(seed)
        profile = Profile(kind='random', seed=seed, center=0.15 + rng.uniform(-0.01, 0.01),
                          amplitude=0.05 * rng.uniform(0.8, 1.2))
    rec = simulate(sc.rig, sc.duration, kvsa_reference=sc.kvsa, wall=Wall(sc.kw, sc.dw),
                   profile=profile, effects=sc.effects)
    res = estimate(sc.rig, rec.t, rec.y, rec.t, rec.u, sc.config, sc.svf)
    kw, dw = res.x[:, State.KW], res.x[:, State.DW]
    late = rec.t > 20.0
    err = (kw - sc.kw) / sc.kw
    contact = np.flatnonzero(res.contact)
    t0 = rec.t[contact[0]] if contact.size else math.nan
    t2 = time_to_2pc(rec.t, kw, sc.kw, t0, sc.rig.ts)
    if abs(err[-1]) > 0.02:             # never settled
        t2 = math.inf
    kwv, kwlo, kwhi = res.final('kw')
    dwv, dwlo, dwhi = res.final('dw')
    return Outcome(
        kw_rms=float(np.sqrt(np.mean(err[late] ** 2))), kw_final=kwv, kw_low=kwlo,
        kw_high=kwhi, dw_final=dwv, dw_low=dwlo, dw_high=dwhi,
        dw_mean=float(np.mean(dw[late])), t_within_2pct=float(t2),
        nees_kw=float((kwv - sc.kw) ** 2 / res.var[-1, State.KW]),
        nees_dw=float((dwv - sc.dw) ** 2 / res.var[-1, State.DW]))
