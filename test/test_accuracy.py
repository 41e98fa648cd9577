"""Estimator accuracy on the report's scenarios (looser versions of the benchmark targets).

``benchmarks/accuracy.py`` prints the full table; these bounds keep it from regressing.
"""
from dataclasses import replace

import numpy as np
import pytest

from vss_ros.estimator import EstimatorConfig
from vss_ros.pipeline import estimate
from vss_ros.profiles import Profile
from vss_ros_sim.plant import simulate, Wall
from vss_ros_sim.scenarios import encoder_rig, ideal_rig, PARASITIC, run, Scenario

pytestmark = pytest.mark.accuracy


def _sc(**kw):
    kw.setdefault('duration', 30.0)
    return Scenario(name='test', **kw)


@pytest.mark.parametrize('kw', [200.0, 1000.0])
def test_ideal_rig_kw_within_a_tenth_of_a_percent(kw):
    o = run(_sc(rig=ideal_rig(), kw=kw))
    assert o.kw_rms < 1e-3
    assert o.t_within_2pct < 2.0
    assert o.dw_low <= 2.0 <= o.dw_high


@pytest.mark.parametrize('kvsa', [200.0, 400.0, 800.0])
def test_10_bit_rig_kw_within_one_percent_and_converges_in_2_s(kvsa):
    o = run(_sc(rig=encoder_rig(10, 200.0), kvsa=kvsa, effects=PARASITIC))
    assert o.kw_rms < 0.01
    assert o.t_within_2pct < 2.0
    assert o.kw_low <= 1000.0 <= o.kw_high


def test_10_bit_dw_is_reported_as_not_identifiable_not_as_a_confident_wrong_value():
    o = run(_sc(rig=encoder_rig(10, 200.0)))
    assert o.dw_low <= 2.0 <= o.dw_high
    assert o.dw_low < 0.0  # the interval says: cannot tell Dw = 2 from no damping


@pytest.mark.parametrize('dw', [2.0, 50.0, 500.0])
def test_14_bit_400_hz_dw_within_ten_percent(dw):
    o = run(_sc(rig=encoder_rig(14, 400.0), dw=dw, duration=60.0))
    assert abs(o.dw_final - dw) / dw < 0.10


def test_without_belt_anticipation_kw_is_too_high_by_the_series_factor():
    rig = encoder_rig(10, 200.0)
    o = run(_sc(rig=rig, config=EstimatorConfig(belt_anticipation=False)))
    factor = (400.0 + rig.belt_stiffness) / rig.belt_stiffness
    assert o.kw_final / 1000.0 == pytest.approx(factor, rel=0.03)


def test_intervals_cover_the_truth_over_random_motions():
    sc = _sc(rig=encoder_rig(10, 200.0), effects=PARASITIC)
    outs = [run(sc, seed) for seed in (1, 2, 3, 4)]
    assert sum(o.kw_low <= 1000.0 <= o.kw_high for o in outs) >= 3
    assert all(o.kw_rms < 0.01 for o in outs)


def test_update_law_on_the_ideal_rig_keeps_kw_within_half_a_percent():
    sc = _sc(rig=ideal_rig(), config=EstimatorConfig(alpha_k=300.0, alpha_d=300.0))
    o = run(sc)
    assert o.kw_rms < 5e-3
    o_off = run(replace(sc, config=EstimatorConfig(alpha_k=300.0, alpha_d=300.0,
                                                   ul_instrument=False)))
    assert o_off.kw_rms < 5e-3



def test_filter_predicts_the_motors_through_their_lag():
    """On the ideal rig the motor encoders' innovations are at their resolution: the drives'
    first-order lag is in the filter's input. Taken as a longer delay q2 was
    predicted 0.2 mrad off at 400 Hz in a brisk motion."""
    rig = ideal_rig(400.0)
    rec = simulate(rig, 5.0, kvsa_reference=763.0, wall=Wall(1008.6, 17.1),
                   profile=Profile(kind='multisine', frequency=1.5, amplitude=0.073,
                                   center=0.172))
    res = estimate(rig, rec.t, rec.y, rec.t, rec.u, EstimatorConfig())
    iq = res.innov[int(rig.sample_rate):, 1:3]
    assert np.nanmax(np.abs(iq)) < 1e-6, np.nanmax(np.abs(iq), axis=0)
