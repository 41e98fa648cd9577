"""The estimator as shipped (no settings given) where the rig file's wall place is wrong, the
wall damped enough for the string's clip, or the wall changes, on the project's plant and on
the independent one (``reference_plant``, replayed through a bag as ``vss replay`` does), 60 s,
Kvsa 400: every 95 % interval holds the truth from 3 s in (while the place is on trial too) and
at the end; a wall 3 mm off is rejected as the rig file's, the offset named, and found within
1 %; where the rig file is right its place stays in use."""
from functools import lru_cache
from pathlib import Path
import tempfile

import numpy as np
import pytest

from vss_ros.bag import read_recording
from vss_ros.estimator import EstimatorConfig, State
from vss_ros.pipeline import estimate
from vss_ros.profiles import Profile
from vss_ros.replay import replay
from vss_ros.rig import DEFAULT_RIG, load_rig
from vss_ros_sim.plant import simulate, Wall
from vss_ros_sim.reference_plant import (
    read_rig_yaml,
    ReferenceWall,
    simulate_reference,
    write_reference_bag,
)

pytestmark = pytest.mark.accuracy

# name: (bits, rate, [(t [s], Kw, Dw, place offset [m])])
CASES = {
    'wall 3 mm further': (10, 200.0, [(0.0, 1000.0, 2.0, 0.003)]),
    'wall 3 mm nearer': (10, 200.0, [(0.0, 1000.0, 2.0, -0.003)]),
    'Dw 500, clip, 14 bit': (14, 400.0, [(0.0, 1000.0, 500.0, 0.0)]),
    'Kw 1000 -> 200': (10, 200.0, [(0.0, 1000.0, 2.0, 0.0), (30.0, 200.0, 2.0, 0.0)]),
    'Kw 200 -> 1000': (10, 200.0, [(0.0, 200.0, 2.0, 0.0), (30.0, 1000.0, 2.0, 0.0)]),
}
FREQS = (0.21, 0.37, 0.59, 0.83, 1.31)     # [Hz] the independent plant's motion


@lru_cache(maxsize=None)
def _recording(plant: str, name: str):
    """(rig, t, y, u_t, u) or the bag's data of the case, 60 s, Kvsa 400."""
    bits, rate, walls = CASES[name]
    rig = load_rig().replace(output_encoder_bits=bits, sample_rate=rate)
    if plant == 'plant':
        ws = [(t, Wall(kw, dw, rig.wall_rest + off)) for t, kw, dw, off in walls]
        fast = dict(frequency=2.5 if bits == 14 else 1.0, amplitude=0.08)
        rec = simulate(rig, 60.0, kvsa_reference=400.0, wall=ws if len(ws) > 1 else ws[0][1],
                       profile=Profile(kind='random', seed=3, **fast))
        return rig, rec
    ws = [ReferenceWall(kw, dw, rig.wall_rest + off, t) for t, kw, dw, off in walls]
    rec = simulate_reference(read_rig_yaml(DEFAULT_RIG), 60.0, ws, kvsa=400.0, q2_mean=0.1,
                             q2_amplitude=0.1, frequencies=FREQS, bits=bits, rate=rate)
    with tempfile.TemporaryDirectory() as tmp:
        write_reference_bag(Path(tmp) / 'bag', rec)
        return rig, read_recording(Path(tmp) / 'bag', rig)


def _estimate(plant: str, name: str, config: EstimatorConfig | None = None):
    rig, rec = _recording(plant, name)
    if plant == 'plant':
        return estimate(rig, rec.t, rec.y, rec.t, rec.u, config)
    return replay(rec, rig, config)


def _inputs(rig, rec):
    """The estimator's inputs of a plant recording, as ``pipeline.estimate`` makes them."""
    from vss_ros.pipeline import _ul_inputs, command_index
    from vss_ros.svf import discretise, svf_run, SvfConfig
    svf = SvfConfig()
    states = svf_run(*discretise(svf.wn, svf.a, rig.ts), np.ascontiguousarray(rec.y))
    ci = command_index(rec.t, rec.t, rig)
    u = np.where(ci[:, None] >= 0, rec.u[np.clip(ci, 0, None)], 0.0)
    ul = _ul_inputs(states, rig.physics_array(), True)
    return np.column_stack([rec.y, states[:, 1, 0]]), u, ul


@pytest.mark.parametrize('plant', ['plant', 'reference'])
@pytest.mark.parametrize('name', list(CASES))
def test_as_shipped_every_interval_holds_the_truth(plant, name):
    walls = CASES[name][2]
    kw_true, dw_true, offset = walls[-1][1:]
    res = _estimate(plant, name)
    kw, low, high = res.final('kw')
    assert low <= kw_true <= high, (kw, low, high)
    # from 3 s in, while the place is on trial too: the interval holds the truth
    t = res.t - res.t[0]
    truth = np.where(t >= walls[-1][0], kw_true, walls[0][1])
    held = np.abs(res.kw - truth) <= 1.96 * np.sqrt(res.var[:, State.KW])
    assert held[t > 3.0].mean() > 0.97, held[t > 3.0].mean()
    dw, dlow, dhigh = res.final('dw')
    assert dlow <= dw_true <= dhigh, (dw, dlow, dhigh)
    if offset:
        assert abs(kw / kw_true - 1.0) < 0.01, kw
        assert res.place_rejected - res.t[0] < 20.0
        assert res.place_offset == pytest.approx(offset, abs=0.0005)
        assert res.final('wall_rest')[1] <= load_rig().wall_rest + offset <= \
            res.final('wall_rest')[2]
    else:
        assert res.place_rejected is None and np.isnan(res.place_offset)


def test_step_by_step_rejects_at_the_sample_the_whole_run_does():
    from vss_ros.estimator import Estimator
    rig = load_rig()
    rec = simulate(rig, 25.0, kvsa_reference=400.0, wall=Wall(1000.0, 2.0, rig.wall_rest + 0.003),
                   profile=Profile(kind='random', seed=3, amplitude=0.08))
    whole = estimate(rig, rec.t, rec.y, rec.t, rec.u)
    assert whole.place_rejected is not None
    z, u, ul = _inputs(rig, rec)
    est = Estimator(rig)
    xs = []
    for k in range(z.shape[0]):
        xs.append(est.step(z[k], u[k], ul[k])[0])
        if k == 10:                         # a setting changed live keeps the test going
            est.configure(est.config.replace(kw_noise=0.5))
    assert est.place_rejected
    assert rec.t[est.place_rejected_at] == whole.place_rejected
    assert est.place_offset == pytest.approx(whole.place_offset, rel=1e-9)
    np.testing.assert_allclose(np.array(xs), whole.x, rtol=1e-9, atol=1e-12)
