"""Plant simulation: determinism, timing, and every effect of the catalogue doing what it says."""
import math

import numpy as np
from numpy.testing import assert_allclose
import pytest

from vss_ros.effects import EffectError, Effects, parse_effect
from vss_ros.profiles import Profile
from vss_ros.rig import load_rig
from vss_ros_sim.plant import simulate, TRUTH_NAMES, Wall

RIG = load_rig()
FINE = RIG.replace(output_encoder_bits=24, q1_resolution=1e-10, q2_resolution=1e-10)
T = {n: i for i, n in enumerate(TRUTH_NAMES)}


def test_simulation_is_deterministic():
    a = simulate(RIG, 5.0, profile=Profile(kind='random', seed=3))
    b = simulate(RIG, 5.0, profile=Profile(kind='random', seed=3))
    assert np.array_equal(a.y, b.y) and np.array_equal(a.u, b.u)


def test_encoders_are_quantised_at_the_rig_resolution():
    rec = simulate(RIG, 3.0)
    steps = rec.y[:, 0] / RIG.r_resolution
    assert_allclose(steps, np.round(steps), atol=1e-6)
    assert np.max(np.abs(rec.y[:, 0] - rec.truth[:, T['r']])) <= RIG.r_resolution / 2 + 1e-12


def test_static_balance_matches_the_series_stiffness():
    rec = simulate(FINE, 6.0, kvsa_reference=400.0, wall=Wall(1000.0, 2.0),
                   profile=Profile(kind='hold', center=0.15))
    tr = rec.truth[-1]
    keff = 400.0 * RIG.belt_stiffness / (400.0 + RIG.belt_stiffness)
    torque = tr[T['wall_force']] * RIG.lever_length
    assert torque == pytest.approx(keff * (tr[T['q2']] - tr[T['r']]), rel=2e-3)


def test_command_takes_effect_after_the_command_delay():
    rec = simulate(FINE, 1.0, profile=Profile(kind='sine', center=0.15, ramp=0.3))
    first_cmd = np.flatnonzero(np.abs(rec.u[:, 1]) > 0)[0]
    first_motion = np.flatnonzero(np.abs(rec.truth[:, T['q2']]) > 0)[0]
    assert (first_motion - first_cmd) * RIG.ts == pytest.approx(RIG.command_delay + RIG.ts,
                                                                abs=RIG.ts / 2)


def test_backlash_takes_up_half_the_play_under_load():
    w = 0.02
    rec = simulate(FINE, 6.0, wall=Wall(1000.0, 2.0), profile=Profile(kind='hold'),
                   effects=Effects(backlash_width=w))
    tr = rec.truth[-1]
    tau = tr[T['tau_s']]
    stretch = tau / RIG.belt_stiffness
    play = tr[T['q2']] - tr[T['q2s']] - stretch
    assert play == pytest.approx(w / 2, rel=1e-3)


def test_coulomb_friction_makes_the_output_stick():
    rec = simulate(FINE, 6.0, wall=Wall(1000.0, 2.0), profile=Profile(kind='hold'),
                   effects=Effects(coulomb_friction_torque=0.05))
    rd = rec.truth[int(4.0 / RIG.ts):, T['r_dot']]
    assert np.all(rd == 0.0)


def test_sensor_delay_shifts_the_output_reading():
    d = 0.010  # two samples exactly
    rec = simulate(FINE, 4.0, effects=Effects(sensor_delay=d))
    lag = int(round(d / RIG.ts))
    assert_allclose(rec.y[lag + 400:, 0], rec.truth[400:-lag, T['r']], atol=2e-5)


def test_spring_saturation_caps_the_deflection():
    rec = simulate(FINE, 6.0, kvsa_reference=150.0, wall=Wall(1000.0, 2.0),
                   profile=Profile(center=0.25), effects=Effects(spring_saturation_limit=0.01))
    free = simulate(FINE, 6.0, kvsa_reference=150.0, wall=Wall(1000.0, 2.0),
                    profile=Profile(center=0.25))
    assert free.truth[:, T['phi']].max() > 0.02
    assert rec.truth[:, T['phi']].max() < 0.0115


def test_hunt_crossley_wall_force():
    rec = simulate(FINE, 4.0, wall=Wall(20000.0, 2.0), effects=Effects(hunt_crossley_exponent=1.5))
    tr = rec.truth[-1]
    delta = tr[T['r']] * RIG.lever_length - RIG.wall_rest
    dn = delta ** 1.5
    expected = 20000.0 * dn + 2.0 * dn * RIG.lever_length * tr[T['r_dot']]
    assert tr[T['wall_force']] == pytest.approx(expected, rel=1e-9)


def test_belt_damping_obeys_the_node_equation():
    rb = 2.0
    rec = simulate(FINE, 4.0, effects=Effects(belt_damping=rb), profile=Profile(frequency=2.0))
    tr = rec.truth
    s = tr[:, T['q2']] - tr[:, T['q2s']]
    sdot = np.gradient(s, RIG.ts)
    lhs = RIG.belt_stiffness * s + rb * sdot
    k = slice(400, -5)
    scale = np.abs(tr[k, T['tau_s']]).max()
    assert np.abs(lhs[k] - tr[k, T['tau_s']]).max() < 2e-3 * scale
    # and the damping term matters: without it the balance is off by far more
    assert np.abs(RIG.belt_stiffness * s[k] - tr[k, T['tau_s']]).max() > 5e-3 * scale


@pytest.mark.parametrize('text,match', [
    ('spring_saturation:limit=-1', 'must be a number >= 0'),
    ('hunt_crossley:exponent=3', 'within 1.0..2.0'),
    ('sensor_delay:delay=abc', 'must be a number'),
    ('backlash', 'takes width='),
])
def test_bad_effects_are_refused(text, match):
    with pytest.raises(EffectError, match=match):
        parse_effect(text)


def test_active_effects_use_the_catalogue_names_and_keys():
    e = parse_effect('backlash:width=0.01', parse_effect('sensor_delay:delay=0.01'))
    assert e.active() == {'backlash': {'width': 0.01}, 'sensor_delay': {'delay': 0.01}}
    assert math.isinf(Effects().spring_saturation_limit)


def test_plant_output_and_drives_are_integrated_to_second_order_or_exactly():
    """Halving the plant's step nearly quarters its error against a 64-times finer one (the
    damping split trapezoidally; a first-order step: halved), and the
    drives' lag is integrated exactly (their positions do not depend on the step)."""
    rig = FINE.replace(sample_rate=400.0, belt_stiffness=1e9)
    kw = dict(kvsa_reference=466.0, wall=Wall(481.2, 108.1),
              profile=Profile(kind='multisine', frequency=1.77, amplitude=0.065, center=0.174))
    runs = {n: simulate(rig, 3.0, substeps=n, **kw) for n in (4, 8, 256)}
    r = TRUTH_NAMES.index('r')
    err = {n: np.max(np.abs(runs[n].truth[:, r] - runs[256].truth[:, r])) for n in (4, 8)}
    assert err[4] / err[8] > 3.0, err
    q2 = TRUTH_NAMES.index('q2')
    assert np.max(np.abs(runs[4].truth[:, q2] - runs[256].truth[:, q2])) < 1e-10


def test_torque_disturbance_has_the_spectral_density_it_is_given():
    """The unmodelled torque at the output is white with the density given: the lever on
    its spring, the motors held, shakes with the rate variance ``S / (2 Dvsa J)`` of a
    linear oscillator driven by white torque of density S (within the spread of 300 s of
    a 1.8 s decay), and one seed gives one recording."""
    rig = RIG.replace(output_encoder_bits=24)
    kw = dict(kvsa_reference=400.0, wall=Wall(1000.0, 2.0, 1.0),
              profile=Profile(kind='random', seed=1, amplitude=0.0),
              effects=parse_effect('torque_disturbance:torque=0.002'))
    rec = simulate(rig, 300.0, seed=1, **kw)
    rate = rec.truth[2000:, TRUTH_NAMES.index('r_dot')]
    expected = 0.002 ** 2 / (2.0 * rig.output_damping * rig.output_inertia)
    assert abs(rate.var() / expected - 1.0) < 0.15, rate.var() / expected
    assert rec.meta['effects'] == {'torque_disturbance': {'torque': 0.002}}
    again = simulate(rig, 5.0, seed=1, **kw)
    assert np.array_equal(again.y, rec.y[:again.y.shape[0]])
    other = simulate(rig, 5.0, seed=2, **kw)
    assert not np.array_equal(other.y, again.y)

