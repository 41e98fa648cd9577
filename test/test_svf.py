"""State variable filter: derivatives of known signals, and the delay as a function of Wn."""
import math

import numpy as np
import pytest

from vss_ros.svf import continuous_matrices, discretise, group_delay, StateVariableFilter, svf_run


def _response(wn, a, w):
    """Complex gain of H(s) = wn^4 / (s^2 + 2 a wn s + wn^2)^2 at s = j w."""
    s = 1j * w
    return wn ** 4 / (s * s + 2 * a * wn * s + wn * wn) ** 2


@pytest.mark.parametrize('wn', [2 * math.pi * 10, 2 * math.pi * 30])
def test_derivative_states_match_the_analytic_derivatives_of_a_sine(wn):
    # a fine sample time: the 3rd derivative of a zero-order-held input ripples at the sample
    # rate by about (Wn ts)^3 relative to its amplitude
    a, ts, f = 0.9, 1e-4, 1.3
    w = 2 * math.pi * f
    t = np.arange(40000) * ts
    u = np.sin(w * t)
    out = svf_run(*discretise(wn, a, ts), u[:, None])[:, :, 0]
    # row k holds the states at t(k+1) of the zero-order-held input, which lags by half a
    # sample: the continuous response at t(k) + ts/2, to first order in ts
    H = _response(wn, a, w) * np.exp(1j * w * ts / 2)
    tail = t > 2.0
    for k in range(4):
        expected = np.imag((1j * w) ** k * H * np.exp(1j * w * t))
        err = np.max(np.abs(out[tail, k] - expected[tail])) / w ** k
        assert err < (2e-3, 2e-3, 5e-3, 3e-2)[k], f'derivative {k}: max error {err:.2e}'


def test_constant_input_is_a_fixed_point_with_zero_derivatives():
    f = StateVariableFilter(wn=100.0, a=0.8, ts=0.005, channels=2)
    for _ in range(10):
        x = f.step([0.3, -2.0])
    np.testing.assert_allclose(x[0], [0.3, -2.0], rtol=1e-12)
    np.testing.assert_allclose(x[1:], 0.0, atol=1e-12)


def test_delay_falls_with_bandwidth_as_4a_over_wn():
    """Measured delay of the filtered signal for a slow ramp-like input, against 4a/Wn."""
    a, ts = 0.9, 0.005
    t = np.arange(8000) * ts
    u = 0.1 * np.sin(2 * math.pi * 0.2 * t)
    delays = []
    for wn in (20.0, 50.0, 100.0, 200.0):
        y = svf_run(*discretise(wn, a, ts), u[:, None])[:, 0, 0]
        # delay of the filtered signal: phase lag at 0.2 Hz divided by the frequency
        w = 2 * math.pi * 0.2
        tail = t > 10.0
        c = np.exp(-1j * w * t[tail])
        lag = -np.angle(np.sum(y[tail] * c) / np.sum(u[tail] * c)) / w
        delays.append(lag)
        phase_delay = -np.angle(_response(wn, a, w)) / w
        assert lag == pytest.approx(phase_delay - ts / 2, rel=0.01)
        assert lag == pytest.approx(group_delay(wn, a) - ts / 2, rel=0.10)
    assert all(d1 > d2 for d1, d2 in zip(delays, delays[1:]))
    print('SVF delay [ms] at Wn 20, 50, 100, 200 rad/s:', [round(1e3 * d, 2) for d in delays])


@pytest.mark.parametrize('wn,a', [(0.0, 0.7), (-1.0, 0.7), (math.nan, 0.7), (10.0, 0.0)])
def test_bad_filter_settings_are_refused(wn, a):
    with pytest.raises(ValueError, match='must be a finite number > 0'):
        continuous_matrices(wn, a)


def test_grid_svf_on_a_stream_with_gaps_equals_the_offline_filter():
    """Live (slots with gaps, a NaN channel) = offline (``svf_run`` over ``hold_missing``)."""
    from vss_ros.pipeline import hold_missing
    from vss_ros.svf import GridSvf
    rng = np.random.default_rng(1)
    y = np.cumsum(rng.normal(size=(400, 3)), axis=0) * 1e-3
    y[[50, 51, 52, 200]] = np.nan               # samples that never came
    y[120, 1] = np.nan                          # one channel unusable
    wn, a, ts = 2 * math.pi * 10, 0.8, 0.005
    offline = svf_run(*discretise(wn, a, ts), np.ascontiguousarray(hold_missing(y)))
    grid = GridSvf(StateVariableFilter(wn, a, ts, channels=3))
    for k in range(y.shape[0]):
        if np.isnan(y[k]).all():
            continue
        assert np.allclose(grid.step(k, y[k]), offline[k], rtol=0, atol=1e-15)
    assert grid.step(10, y[10]) is None         # not after the last slot: refused
