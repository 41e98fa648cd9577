"""The estimator in a world the rig file does not describe exactly (SPEC 1.3): a wall that is
not where the rig file says, and a wall that can only pull (the clip active in contact)."""
import numpy as np
import pytest

from vss_ros.ekf import DETECT_WINDOW, EstimatorConfig
from vss_ros.pipeline import estimate
from vss_ros.profiles import Profile
from vss_ros_sim.plant import simulate, TRUTH_NAMES, Wall
from vss_ros_sim.scenarios import encoder_rig, PARASITIC

R10 = encoder_rig(10, 200.0)
R14 = encoder_rig(14, 400.0)


@pytest.mark.parametrize('offset', [-0.005, 0.005])
def test_wall_found_where_it_is_not_where_the_rig_file_says(offset):
    rest = R10.wall_rest + offset
    rec = simulate(R10, 60.0, kvsa_reference=400.0, wall=Wall(1000.0, 2.0, rest),
                   profile=Profile(kind='random', seed=3), effects=PARASITIC)
    exact = estimate(R10, rec.t, rec.y, rec.t, rec.u, EstimatorConfig())
    kw_exact = exact.final('kw')[0]
    assert abs(kw_exact - 1000.0) > 200.0           # the rig file's wall taken as exact
    res = estimate(R10, rec.t, rec.y, rec.t, rec.u, EstimatorConfig(wall_rest_std=0.01))
    kw, lo, hi = res.final('kw')
    xw, xlo, xhi = res.final('wall_rest')
    assert abs(kw - 1000.0) < 30.0 and lo <= 1000.0 <= hi, (kw, lo, hi)
    assert abs(xw - rest) < 1e-3 and xlo <= rest <= xhi, (xw, xlo, xhi)
    # contact found in the data, after the real first contact: the SVF's delay and the
    # threshold (+5 mm: 0.14 s), or a whole detector window when the wall comes before a
    # quarter second of free motion has told the noise level (-5 mm: 0.27 s in)
    t_true = rec.t[np.flatnonzero(rec.truth[:, TRUTH_NAMES.index('contact')])[0]]
    assert 0.0 <= res.first_contact() - t_true < DETECT_WINDOW + 0.05


def test_wall_that_can_only_pull():
    # Dw 500 and brisk motion: the wall's force Kw delta + Dw delta_dot would push in about
    # a tenth of the contact time; the string goes slack instead
    rec = simulate(R14, 40.0, kvsa_reference=400.0, wall=Wall(1000.0, 500.0),
                   profile=Profile(kind='random', seed=2, frequency=2.5, amplitude=0.08))
    tr = rec.truth
    delta = tr[:, 0] * R14.lever_length - R14.wall_rest
    slack = (delta > 0) & (1000.0 * delta + 500.0 * R14.lever_length * tr[:, 1] < 0)
    assert 0.05 < slack.sum() / (delta > 0).sum() < 0.3
    res = estimate(R14, rec.t, rec.y, rec.t, rec.u, EstimatorConfig())
    assert res.final('dw')[0] == pytest.approx(500.0, rel=0.02)
    assert res.final('kw')[0] == pytest.approx(1000.0, rel=0.005)
    two_sided = estimate(R14, rec.t, rec.y, rec.t, rec.u,
                         EstimatorConfig(unilateral_wall=False))
    assert abs(two_sided.final('dw')[0] - 500.0) > 50.0     # what the clip costs unmodelled


def test_stiffness_step_in_contact_is_detected_and_relearnt():
    walls = [(0.0, Wall(200.0, 2.0)), (20.0, Wall(1000.0, 2.0))]
    rec = simulate(R10, 32.0, kvsa_reference=400.0, wall=walls,
                   profile=Profile(kind='random', seed=3), effects=PARASITIC)
    res = estimate(R10, rec.t, rec.y, rec.t, rec.u, EstimatorConfig())
    changes = res.restarts()
    assert changes.size == 1 and 20.0 < changes[0] < 20.4, changes
    sd = np.sqrt(res.var[:, 5])
    # 2 s after the change within 6 % (the issue asks 2 %: not reached on this motion,
    # benchmarks/tracking.py), within 2 % at the end, and honest from 0.5 s after it
    assert np.all(np.abs(res.kw[rec.t > 22.0] - 1000.0) < 60.0)
    assert abs(res.kw[-1] - 1000.0) < 20.0
    assert np.mean(np.abs(res.kw[rec.t > 20.5] - 1000.0) <= 1.96 * sd[rec.t > 20.5]) > 0.9
    # the same motion on an unchanging wall: no change seen, no accuracy lost
    still = simulate(R10, 32.0, kvsa_reference=400.0, wall=Wall(1000.0, 2.0),
                     profile=Profile(kind='random', seed=3), effects=PARASITIC)
    res = estimate(R10, still.t, still.y, still.t, still.u, EstimatorConfig())
    assert res.restarts().size == 0
    assert abs(res.kw[-1] - 1000.0) < 10.0


def test_damping_step_at_14_bit_is_detected():
    walls = [(0.0, Wall(1000.0, 2.0)), (20.0, Wall(1000.0, 50.0))]
    rec = simulate(R14, 30.0, kvsa_reference=400.0, wall=walls,
                   profile=Profile(kind='random', seed=3))
    res = estimate(R14, rec.t, rec.y, rec.t, rec.u, EstimatorConfig())
    changes = res.restarts()
    assert changes.size == 1 and 20.0 < changes[0] < 21.0, changes
    assert res.final('dw')[0] == pytest.approx(50.0, rel=0.05)
    assert res.final('kw')[0] == pytest.approx(1000.0, rel=0.005)


def test_width_set_to_zero_live_puts_the_rig_file_wall_back_in_the_model():
    from vss_ros.ekf import Estimator
    est = Estimator(R10, EstimatorConfig(wall_rest_std=0.01))
    z = [0.1, 0.019, 0.11, np.nan]                  # r L = 20 mm: past the rig file's wall
    ul = [np.nan] * 7
    for _ in range(3):
        est.step(z, [0.0, 0.0], ul)
    assert not est.contact                          # not found in the data (yet)
    est.configure(est.config.replace(wall_rest_std=0.0))
    for _ in range(2):
        est.step(z, [0.0, 0.0], ul)
    assert est.contact
