"""Rig physics: closed forms, inverses, and every Jacobian against finite differences."""
import math

from hypothesis import given, settings
from hypothesis import strategies as st
from numpy.testing import assert_allclose
import pytest

from vss_ros import model
from vss_ros.rig import load_rig

RIG = load_rig()
K, LP = RIG.spring_stiffness, RIG.pivot_travel


def fd(f, x, h):
    return (f(x + h) - f(x - h)) / (2.0 * h)


def test_zero_deflection_stiffness_range_matches_the_spec():
    # docs/model.md §1.6: 0.7 to 900 Nm/rad for q1 from 0.047 to 0.0145 m
    assert model.zero_deflection_stiffness(0.047, K, LP) == pytest.approx(0.7, abs=0.15)
    assert model.zero_deflection_stiffness(0.0145, K, LP) == pytest.approx(900.0, rel=0.03)


@pytest.mark.parametrize('k0', [1.0, 200.0, 400.0, 800.0])
def test_q1_for_stiffness_inverts_k0(k0):
    q1 = model.q1_for_stiffness(k0, K, LP)
    assert model.zero_deflection_stiffness(q1, K, LP) == pytest.approx(k0, rel=1e-12)


@pytest.mark.parametrize('q1', [0.015, 0.019, 0.03, 0.045])
def test_dk0_and_d2k0_match_finite_differences(q1):
    f = lambda q: model.zero_deflection_stiffness(q, K, LP)  # noqa: E731
    assert model.dk0_dq1(q1, K, LP) == pytest.approx(fd(f, q1, 1e-7), rel=1e-6)
    g = lambda q: model.dk0_dq1(q, K, LP)  # noqa: E731
    assert model.d2k0_dq1(q1, K, LP) == pytest.approx(fd(g, q1, 1e-7), rel=1e-6)


@pytest.mark.parametrize('q1,q2,r', [(0.019, 0.15, 0.137), (0.015, 0.2, 0.05),
                                     (0.03, -0.1, 0.05)])
def test_kvsa_partials_match_finite_differences(q1, q2, r):
    d1, d2, dr = model.kvsa_partials(q1, q2, r, K, LP)
    h = 1e-7
    assert d1 == pytest.approx(fd(lambda q: model.kvsa(q, q2 - r, K, LP), q1, h), rel=1e-6)
    assert d2 == pytest.approx(fd(lambda q: model.kvsa(q1, q - r, K, LP), q2, h), rel=1e-5)
    assert dr == pytest.approx(fd(lambda x: model.kvsa(q1, q2 - x, K, LP), r, h), rel=1e-5)


def test_kvsa_is_the_derivative_of_the_exact_spring_torque():
    k0 = 400.0
    for phi in (0.0, 0.05, 0.1, 0.3):
        dtau = fd(lambda p: model.spring_torque(k0, p), phi, 1e-7)
        assert dtau == pytest.approx(k0 * math.cos(2 * phi), rel=1e-7)
    # linearised K0 phi vs exact torque at 0.1 rad: 0.7 % (docs/model.md §1.1)
    assert model.spring_torque(k0, 0.1) / (k0 * 0.1) - 1.0 == pytest.approx(-0.0067, abs=2e-4)


@pytest.mark.parametrize('d', [-0.05, -0.004, 0.0, 0.003, 0.02, 0.2])
@pytest.mark.parametrize('half_play', [0.0, 0.005])
def test_series_deflection_balances_belt_and_spring(d, half_play):
    k0, kb = 400.0, RIG.belt_stiffness
    phi = model.series_deflection(d, k0, kb, half_play, 0.0, 0.0, math.inf, 0.0)
    belt = kb * model.dead_zone(d - phi, half_play)
    assert belt == pytest.approx(model.spring_torque(k0, phi), abs=1e-9)
    if abs(d) <= half_play:
        assert phi == 0.0


@pytest.mark.parametrize('d', [-0.2, -0.05, 0.0, 1e-5, 0.03, 0.1, 0.3])
@pytest.mark.parametrize('k0', [50.0, 400.0, 800.0])
@pytest.mark.parametrize('belt', [True, False])
def test_exact_torque_through_kvsa_is_the_spring_torque(d, k0, belt):
    # the estimator's form: from Kvsa at the spring's own deflection (the tangent there)
    # back to K0/2 sin(2 phi_s), with the belt in series and without it
    kb = RIG.belt_stiffness
    ps = model.series_deflection(d, k0, kb, 0.0, 0.0, 0.0, math.inf, 0.0) if belt else d
    kv = k0 * math.cos(2.0 * ps)
    tau, dphi, dkv = model.spring_torque_exact(kv, kb, d, belt)
    assert tau == pytest.approx(model.spring_torque(k0, ps), rel=1e-9, abs=1e-12)
    assert dphi == pytest.approx(fd(lambda x: model.spring_torque_exact(kv, kb, x, belt)[0],
                                    d, 1e-7), rel=1e-6)
    assert dkv == pytest.approx(fd(lambda k: model.spring_torque_exact(k, kb, d, belt)[0],
                                   kv, 1e-4), rel=1e-6, abs=1e-9)


def test_series_stiffness_is_the_small_deflection_slope():
    k0, kb = 400.0, RIG.belt_stiffness
    slope = fd(lambda d: model.spring_torque(
        k0, model.series_deflection(d, k0, kb, 0.0, 0.0, 0.0, math.inf, 0.0)), 0.0, 1e-6)
    assert slope == pytest.approx(model.series_stiffness(k0, kb), rel=1e-6)


def test_spring_saturation_adds_the_stop_beyond_the_limit():
    k0 = 400.0
    below = model.spring_torque_limited(k0, 0.009, 0.01, 5000.0)
    above = model.spring_torque_limited(k0, 0.012, 0.01, 5000.0)
    assert below == pytest.approx(model.spring_torque(k0, 0.009))
    assert above == pytest.approx(model.spring_torque(k0, 0.012) + 5000.0 * 0.002)


def test_wall_is_unilateral_and_hunt_crossley_reduces_to_kelvin_voigt():
    assert model.wall_force(-0.01, 0.5, 1000.0, 2.0, 1.0) == 0.0
    assert model.wall_force(0.001, -10.0, 1000.0, 2.0, 1.0) == 0.0  # a string cannot push
    assert model.wall_force(0.01, 0.1, 1000.0, 2.0, 1.0) == pytest.approx(10.2)
    hc = 1000.0 * 0.01 ** 1.5 + 2.0 * 0.01 ** 1.5 * 0.1
    assert model.wall_force(0.01, 0.1, 1000.0, 2.0, 1.5) == pytest.approx(hc)
    assert_allclose(model.wall_force(0.0, 1.0, 1000.0, 2.0, 1.0), 0.0)


@settings(max_examples=300, deadline=None)
@given(d=st.floats(-0.3, 0.3), k0=st.floats(1.0, 900.0), half=st.floats(0.0, 0.02),
       rb_dt=st.floats(0.0, 1e5), s_prev=st.floats(-0.01, 0.01),
       limit=st.one_of(st.just(math.inf), st.floats(0.002, 0.2)))
def test_series_deflection_always_balances_the_node(d, k0, half, rb_dt, s_prev, limit):
    kb, k_stop = RIG.belt_stiffness, 5000.0
    phi = model.series_deflection(d, k0, kb, half, rb_dt, s_prev, limit, k_stop)
    s = model.dead_zone(d - phi, half)
    belt = (kb + rb_dt) * s - rb_dt * s_prev
    tau = model.spring_torque_limited(k0, phi, limit, k_stop)
    assert math.isfinite(phi) and abs(phi) <= math.pi / 4
    assert belt == pytest.approx(tau, abs=1e-9 * (1.0 + kb + rb_dt + k_stop))
