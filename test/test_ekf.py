"""EKF + update law: Jacobians, covariance invariants, contact and missing-sample handling."""
import math

import numpy as np
from numpy.testing import assert_allclose
import pytest

from vss_ros.estimator import ConfigError, Estimator, EstimatorConfig, N_STATES, State
from vss_ros.estimator.config import kernel_config, new_history, new_memory, process_noise
from vss_ros.estimator.layout import Cfg
from vss_ros.estimator.predict import ekf_predict
from vss_ros.estimator.update import ekf_update
from vss_ros.model import spring_deflection, zero_deflection_stiffness
from vss_ros.rig import load_rig
from vss_ros.svf import group_delay, SvfConfig

RIG = load_rig()


def _predict(x, cfg, u=(0.001, 0.2, 0.0004, -0.03),
             ul=(0.05, 0.1, 0.3, 0.12, 0.35, 1.0, 0.13)):
    phys = RIG.physics_array()
    x = np.array(x, dtype=float)
    P = np.eye(N_STATES)
    F = ekf_predict(x, P, np.array(u), np.array(ul), kernel_config(RIG, cfg), phys,
                    process_noise(cfg, RIG), new_memory(found=True), new_history(RIG))
    return x, F


@pytest.mark.parametrize('cfg', [EstimatorConfig(),
                                 EstimatorConfig(n_substeps=1, belt_anticipation=False),
                                 EstimatorConfig(kvsa_noise=0.0),
                                 EstimatorConfig(backlash_width=0.004, belt_damping=30.0,
                                                 hunt_crossley_exponent=1.4),
                                 EstimatorConfig(spring_saturation_limit=0.005,
                                                 coulomb_friction_torque=0.1)])
def test_prediction_jacobian_matches_finite_differences(cfg):
    x0 = np.array([0.137, 0.12, 0.019, 0.15, 395.0, 800.0, 3.0, 0.0113, 2e-6])
    _, F = _predict(x0, cfg)
    num = np.zeros((N_STATES, N_STATES))
    for j in range(N_STATES):
        h = 1e-6 * max(1.0, abs(x0[j]))
        xp, xm = x0.copy(), x0.copy()
        xp[j] += h
        xm[j] -= h
        num[:, j] = (_predict(xp, cfg)[0] - _predict(xm, cfg)[0]) / (2 * h)
    assert_allclose(F, num, rtol=1e-5, atol=5e-8)


@pytest.mark.parametrize('std', [0.0, 0.005])
def test_covariance_stays_symmetric_positive_definite(std):
    # with the rig file's wall taken as exact (std 0) the wall position has no variance
    est = Estimator(RIG, EstimatorConfig(wall_rest_std=std))
    rng = np.random.default_rng(1)
    for k in range(2000):
        t = k * RIG.ts
        r = 0.137 + 0.04 * math.sin(math.pi * t)
        z = np.array([round(r / RIG.r_resolution) * RIG.r_resolution, 0.019, r + 0.013,
                      np.nan])
        _, P = est.step(z + [rng.normal(0, 1e-5), 0, 0, 0], [0.0, 0.0], [np.nan] * 7)
        assert_allclose(P, P.T, atol=0.0)
    keep = [i for i in range(N_STATES) if std > 0.0 or i != State.WALL_REST]
    # on the correlations (the variances span 1e-12 .. 1e7: on P itself a positive definite
    # matrix can show an eigenvalue of -1e-26)
    Pk = P[np.ix_(keep, keep)]
    d = np.sqrt(np.diag(Pk))
    assert np.linalg.eigvalsh(Pk / np.outer(d, d)).min() > 1e-3


def test_out_of_contact_the_wall_estimate_holds():
    est = Estimator(RIG, EstimatorConfig(kw0=700.0, dw0=3.0))
    for k in range(1000):
        # r = 0.02 rad: r L = 4 mm < xw0 = 10 mm, no contact
        x, P = est.step([0.02 + 1e-3 * math.sin(k * 0.1), 0.019, 0.021, np.nan],
                        [0.0, 0.1 * math.cos(k * 0.1)], [1.0, 0.5, 0.5, 0.5, 0.5, 0.0, 0.02])
    assert not est.contact
    assert x[State.KW] == 700.0 and x[State.DW] == 3.0
    assert P[State.KW, State.KW] == pytest.approx(EstimatorConfig().kw0_std ** 2)


def test_missing_sample_predicts_only():
    est = Estimator(RIG)
    est.step([0.1, 0.019, 0.11, np.nan], [0.0, 0.1], [np.nan] * 7)
    x_before = est.x.copy()
    P_before = est.P.copy()
    est.predict([0.0, 0.1], [np.nan] * 7)
    assert est.x[3] == pytest.approx(x_before[3] + 0.1 * RIG.ts)
    assert est.P[State.R, State.R] > P_before[State.R, State.R]


@pytest.mark.parametrize('bad,match', [
    (dict(alpha_k=-1.0), r'alpha_k = -1.0 is outside 0 \.\. 1e\+07'),
    (dict(alpha_d=math.nan), 'alpha_d must be a number'),
    (dict(n_substeps=0), 'n_substeps'),
    (dict(belt_anticipation=1), 'belt_anticipation must be true or false'),
    (dict(svf_velocity_noise=math.inf), r'svf_velocity_noise must be finite.*0: not read'),
    (dict(schedule_tau=0.0), 'schedule_tau'),
])
def test_bad_settings_are_refused_with_the_reason(bad, match):
    with pytest.raises(ConfigError, match=match):
        EstimatorConfig(**bad)


def test_detectors_take_the_delay_of_the_svf_they_are_fed_by():
    """The contact and change detectors look back over the SVF's delay: that of the filter
    actually running (a literal 0.038 s before, whatever Wn the SVF had)."""
    slow = SvfConfig(wn=2.0 * math.pi * 5.0, a=0.9)
    est = Estimator(RIG, EstimatorConfig(), slow)
    assert est.cfg[Cfg.SVF_DELAY] == pytest.approx(group_delay(slow.wn, slow.a))
    assert est.cfg[Cfg.SVF_DELAY] == pytest.approx(0.1146, abs=1e-4)
    est.configure(EstimatorConfig(change_rate=0.02))         # retuned: the SVF stays
    assert est.cfg[Cfg.SVF_DELAY] == pytest.approx(group_delay(slow.wn, slow.a))
    assert kernel_config(RIG, EstimatorConfig())[Cfg.SVF_DELAY] == pytest.approx(
        group_delay(SvfConfig().wn, SvfConfig().a))


@pytest.mark.parametrize('belt', [True, False])
def test_kvsa_reading_noise_is_propagated_at_the_springs_own_deflection(belt):
    """The Kvsa reading's variance is the encoders' quantisation propagated through the
    reading as it is taken (at the spring's own deflection, the belt's stretch off)."""
    cfg = EstimatorConfig(belt_anticipation=belt)
    kc = kernel_config(RIG, cfg)
    phys = RIG.physics_array()
    z = np.array([0.137, 0.019, 0.137 + 0.06, np.nan])

    def reading(q1, phi):
        k0 = zero_deflection_stiffness(q1, RIG.spring_stiffness, RIG.pivot_travel)
        return k0 * math.cos(2.0 * spring_deflection(phi, k0, RIG.belt_stiffness, belt))

    x = np.array([z[0], 0.0, z[1], z[2], reading(z[1], z[2] - z[0]), 0.0, 0.0, 0.01, 0.0])
    P = np.eye(N_STATES) * 1e-12
    y, s = np.empty(5), np.empty(5)
    ekf_update(x, P, z, kc, phys, new_memory(), y, s)
    h = 1e-7
    dq1 = (reading(z[1] + h, 0.06) - reading(z[1] - h, 0.06)) / (2 * h)
    dphi = (reading(z[1], 0.06 + h) - reading(z[1], 0.06 - h)) / (2 * h)
    km = reading(z[1], 0.06)
    R = ((dq1 * RIG.q1_resolution) ** 2
         + dphi ** 2 * (RIG.q2_resolution ** 2 + RIG.r_resolution ** 2)) / 12.0
    R += (kc[Cfg.KVSA_FLOOR] * (1.0 + km)) ** 2
    # and the pivot encoder's persistent error (state q1_error: a fresh one, step^2 / 12)
    R += (dq1 * RIG.q1_resolution) ** 2 / 12.0
    assert s[4] - 1e-12 == pytest.approx(R, rel=1e-4)


def test_pivot_error_is_kept_while_parked_and_drawn_anew_once_the_pivot_moves():
    """``q1_error``: one quantisation error while the pivot stays within a step of where it
    was drawn (its variance only shrinks), a fresh one (step^2 / 12, uncorrelated) each time
    it has moved a step further; never estimated (its mean stays 0)."""
    est = Estimator(RIG, EstimatorConfig())
    step = RIG.q1_resolution
    fresh = step ** 2 / 12.0

    def sample(q1, k):
        r = 0.05 + 0.01 * math.sin(0.05 * k)
        q1m = round(q1 / step) * step
        return est.step([r, q1m, r + 0.01, np.nan], [0.0, 0.0], [np.nan] * 7)

    var = []
    for k in range(400):                                      # parked
        x, P = sample(0.019 + 0.3 * step * math.sin(0.2 * k), k)
        var.append(P[State.Q1_ERROR, State.Q1_ERROR])
        assert x[State.Q1_ERROR] == 0.0
    assert var[0] == pytest.approx(fresh) and np.all(np.diff(var) <= 1e-30)
    # moving 3 steps per sample (the pivot driven to a new Kvsa): drawn anew at every sample
    q1 = 0.019
    for k in range(400, 440):
        q1 += 3.0 * step
        _, P = est.step([0.05, round(q1 / step) * step, 0.06, np.nan],
                        [3.0 * step / RIG.ts, 0.0], [np.nan] * 7)
        assert P[State.Q1_ERROR, State.Q1_ERROR] == pytest.approx(fresh, rel=0.05)
        qe, kv = State.Q1_ERROR, State.KVSA
        assert abs(P[qe, kv]) < 0.5 * math.sqrt(P[qe, qe] * P[kv, kv])


def test_readings_that_repeat_bit_for_bit_are_counted_once_in_the_wall_interval():
    """A motion periodic in whole samples on a rig quieter than an encoder step reads the
    same counts every period (``ekf._repeats``): found at a search (every 0.25 s), each
    period on counts one more repeat, the first reading that differs ends them; the wall
    variances given out are the filter's times (repeats + 1), the filter's own unchanged."""
    est = Estimator(RIG, EstimatorConfig(kw0=700.0, dw0=3.0))
    period, step = 40, RIG.r_resolution          # 5 Hz at 200 Hz

    def read(v, q):
        return q * round(v / q)

    def sample(k, bump=0.0):
        phase = 2.0 * math.pi * (k % period) / period
        r = read(0.02 + 0.015 * math.sin(phase), step) + bump   # r L < xw0: free
        q2 = read(0.021 + 1e-3 * math.cos(phase), RIG.q2_resolution)
        x, P = est.step([r, 0.019, q2, np.nan], [0.0, 0.1], [1.0, 0.5, 0.5, 0.5, 0.5, 0.0, 0.02])
        return est.periods_repeated, P

    m = [sample(k)[0] for k in range(600)]
    assert m[:period] == [0] * period
    assert all(m[k] == m[k - period] + 1 for k in range(200, 600)), m
    rep, P = sample(600)
    assert rep == m[560] + 1 >= 10
    # out of contact the filter's Kw variance is its prior's: given out (repeats + 1) times
    assert P[State.KW, State.KW] == pytest.approx((rep + 1) * EstimatorConfig().kw0_std ** 2)
    assert est.P[State.KW, State.KW] == pytest.approx(EstimatorConfig().kw0_std ** 2)
    assert sample(601, bump=step)[0] == 0        # one count off: not the same data
    assert [sample(k)[0] for k in range(602, 602 + period)] == [0] * period
