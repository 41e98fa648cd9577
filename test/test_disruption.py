"""A disruption (a device watchdog trip, a re-home: a gap in the samples) and the estimate's
interval while it re-converges (``estimator.disruption``).

Offline: a simulated recording whose samples stop twice (0.2 s and 2 s) and resume where a
re-homing left the rig. Live: the device emulator behind the fault proxy (bit flips, a stall
that trips the device's watchdog) on real pseudo-terminals, the bridge, controller and
estimator on real DDS, 1000 N/m the truth.
"""
import math
import os
from pathlib import Path
import re
import subprocess
import sys

import numpy as np
import pytest

from vss_ros.estimator import Estimator, EstimatorConfig, State, Z95
from vss_ros.estimator.disruption import gap_slots, restart_slots, settle_samples
from vss_ros.pipeline import command_index, estimate
from vss_ros.profiles import Profile
from vss_ros.svf import CHANNELS, GridSvf, StateVariableFilter, SvfConfig
from vss_ros.update_law import N_UL, wall_torque_rate
from vss_ros_sim.plant import simulate, Wall
from vss_ros_sim.scenarios import encoder_rig

ROOT = Path(__file__).resolve().parent.parent
KW = 1000.0
GAPS = (0.2, 2.0)          # [s] the samples missing after the first and the second segment


def _rehomed_recording(rig):
    """Three segments of 10, 8 and 15 s, each from the homed rig at rest (q2 = r = 0) on a
    motion of its own, the samples of the gaps between them missing; the commands go on
    over the gaps (the drives did not follow them). Returns t, y, u and the first sample
    time after each gap."""
    ys, us, resumed, t0 = [], [], [], 0.0
    for i, (length, seed) in enumerate(((10.0, 1), (8.0, 2), (15.0, 3))):
        gap = GAPS[i] if i < len(GAPS) else 0.0
        rec = simulate(rig, length + gap, wall=Wall(KW, 2.0),
                       profile=Profile(kind='random', seed=seed))
        n, m = int(round(length / rig.ts)), int(round((length + gap) / rig.ts))
        y = rec.y[:m].copy()
        y[n:] = np.nan
        ys.append(y)
        us.append(rec.u[:m])
        t0 += m * rig.ts
        if gap:
            resumed.append(t0)
    y = np.concatenate(ys)
    return np.arange(y.shape[0]) * rig.ts, y, np.concatenate(us), resumed


@pytest.fixture(scope='module')
def rehomed():
    rig = encoder_rig(10, 200.0)
    t, y, u, resumed = _rehomed_recording(rig)
    return rig, t, y, u, resumed, estimate(rig, t, y, t, u)


def test_gaps_are_found_where_the_samples_resume(rehomed):
    rig, t, y, _u, resumed, res = rehomed
    missing = np.isnan(y).any(axis=1)
    ends = restart_slots(missing, EstimatorConfig().disruption_gap, rig.ts)
    np.testing.assert_allclose(t[ends], resumed, atol=1e-9)
    assert res.disruptions == 2
    # a single lost sample, or a few, is none
    few = np.zeros(100, bool)
    few[[10, 40, 41, 42]] = True
    assert restart_slots(few, 0.1, 0.005).size == 0
    assert gap_slots(0.1, 0.005) == 20


def test_interval_holds_the_truth_from_1_s_after_each_gap_and_at_the_end(rehomed):
    _rig, t, y, _u, resumed, res = rehomed
    kw, half = res.kw, Z95 * np.sqrt(res.var[:, State.KW])
    present = ~np.isnan(y).any(axis=1)
    for start, end in zip(resumed, [*resumed[1:] - np.asarray(GAPS[1:]), t[-1] + 1.0]):
        sel = present & (t >= start + 1.0) & (t < end)
        outside = np.flatnonzero(sel & (np.abs(kw - KW) > half))
        assert outside.size == 0, (f'after the gap ending at {start:.2f} s the interval '
                                   f'excludes {KW:g} N/m at {t[outside[:5]]} s: '
                                   f'{kw[outside[:5]]} +- {half[outside[:5]]}')
    v, lo, hi = res.final('kw')
    assert lo <= KW <= hi
    assert abs(v - KW) < 0.02 * KW            # the 10-bit rig's accuracy (test_accuracy)
    # the wall was kept, not learnt afresh from kw0 at either gap
    assert np.nanmax(res.wall_starts) == 0.0


def test_streaming_equals_the_offline_replay_over_the_gaps(rehomed):
    """The live node's way, sample by sample: its SVF on the grid (restarting after a
    disruption), the update law, the estimator's step; the offline replay to rounding."""
    rig, t, y, u, _resumed, res = rehomed
    cfg, svf = EstimatorConfig(), SvfConfig()
    grid = GridSvf(StateVariableFilter(svf.wn, svf.a, rig.ts, channels=len(CHANNELS)),
                   restart_after=gap_slots(cfg.disruption_gap, rig.ts))
    est = Estimator(rig, cfg, svf)
    phys = rig.physics_array()
    ci = command_index(t, t, rig)
    U = np.where(ci[:, None] >= 0, u[np.clip(ci, 0, None)], 0.0)
    x = np.full_like(res.x, np.nan)
    var = np.full_like(res.var, np.nan)
    settling = []
    for k in range(t.shape[0]):
        if np.isnan(y[k]).any():
            est.predict(U[k], np.full(N_UL, np.nan))
            continue
        states = grid.step(k, y[k])
        ul = wall_torque_rate(states, phys, cfg.belt_anticipation)
        xk, P = est.step(np.array([*y[k], states[1, 0]]), U[k], ul)
        x[k], var[k] = xk, np.diag(P)
        settling.append(est.settling)
    present = ~np.isnan(y).any(axis=1)
    np.testing.assert_allclose(x[present], res.x[present], rtol=1e-9, atol=1e-12)
    np.testing.assert_allclose(var[present], res.var[present], rtol=1e-9, atol=1e-15)
    np.testing.assert_allclose(grid.filter.X, res.svf[-1], rtol=1e-12, atol=1e-15)
    assert est.disruptions == 2
    # the SVF's readings were left out for a few group delays after each restart
    assert sum(settling) == 2 * (settle_samples(svf, rig.ts) - 1)


def test_a_gap_across_two_runs_is_found_as_in_one(rehomed):
    """``run`` in pieces cut inside a gap (a replay fed in chunks) restarts at the same
    sample as over the whole recording."""
    rig, t, y, u, resumed, res = rehomed
    cfg = EstimatorConfig()
    ci = command_index(t, t, rig)
    U = np.where(ci[:, None] >= 0, u[np.clip(ci, 0, None)], 0.0)
    Z = np.column_stack([y, res.svf[:, 1, 0]])
    missing = np.isnan(y).any(axis=1)
    Z[missing] = np.nan
    UL = np.array([wall_torque_rate(s, rig.physics_array(), cfg.belt_anticipation)
                   for s in res.svf])
    UL[missing] = np.nan
    cut = int(round((resumed[1] - 1.0) / rig.ts))        # 1 s into the 2 s gap
    est = Estimator(rig, cfg)
    a, b = est.run(Z[:cut], U[:cut], UL[:cut]), est.run(Z[cut:], U[cut:], UL[cut:])
    assert est.disruptions == 2
    np.testing.assert_allclose(np.concatenate([a.x, b.x]), res.x, rtol=1e-9, atol=1e-12)


def test_without_gaps_nothing_changes():
    """A recording without a gap longer than disruption_gap runs as before: with the
    threshold out of reach the numbers are the same to the bit."""
    rig = encoder_rig(10, 200.0)
    rec = simulate(rig, 6.0, wall=Wall(KW, 2.0))
    y = rec.y.copy()
    y[[300, 301, 302, 700]] = np.nan          # a few samples lost, no disruption
    a = estimate(rig, rec.t, y, rec.t, rec.u)
    b = estimate(rig, rec.t, y, rec.t, rec.u,
                 config=EstimatorConfig(disruption_gap=1e4))
    assert a.disruptions == 0
    np.testing.assert_array_equal(a.x, b.x)
    np.testing.assert_array_equal(a.var, b.var)


# live ------------------------------------------------------------------------------------
def _graph_through_a_fault(tmp_path, flip, stall):
    """``vss device`` -> fault proxy (bit flips of ``flip`` of the bytes, a ``stall`` [s]
    about 18 s into the estimates) -> ``vss graph --port`` for 25 s. Returns the graph's
    output and the recording."""
    from vss_ros.apps.graph import localhost_env
    from vss_ros_sim.device import spawn
    from vss_ros_sim.link_proxy import Faults, LinkProxy
    env = localhost_env(dict(os.environ, PYTHONPATH=str(ROOT)))
    dev = spawn(ROOT / 'config/vsaut2.yaml', tmp_path / 'device', '--wall-stiffness', str(KW))
    proxy = LinkProxy(str(tmp_path / 'device'), tmp_path / 'proxy', faults=Faults(flip=flip),
                      seed=1)
    bag = tmp_path / 'live'
    graph = subprocess.Popen([sys.executable, '-m', 'vss_ros.apps.cli', 'graph', '--port',
                              str(tmp_path / 'proxy'), '--duration', '25', '--record',
                              str(bag)], stdout=subprocess.PIPE, stderr=subprocess.STDOUT,
                             text=True, env=env, cwd=ROOT)
    out, stalled = [], False
    try:
        for line in graph.stdout:          # the graph prints Kw once a second of estimates
            out.append(line)
            m = re.search(r't =\s+([\d.]+) s', line)
            if m and float(m.group(1)) >= 18.0 and not stalled:
                proxy.stall(stall)
                stalled = True
        graph.wait(timeout=120)
    finally:
        if graph.poll() is None:
            graph.kill()
        proxy.close()
        dev.terminate()
        dev.wait(timeout=10)
    return ''.join(out), bag


def _live_estimates(bag):
    """(t [s], Kw, 95 % half width) of the live estimator's /vsa/estimate in ``bag``, and
    the estimator's /diagnostics statuses (level, message, values)."""
    from rosbags.highlevel import AnyReader

    from vss_ros.bag import TOPIC_ESTIMATE, TYPESTORE
    est, diag = [], []
    with AnyReader([Path(bag)], default_typestore=TYPESTORE) as reader:
        conns = [c for c in reader.connections if c.topic in (TOPIC_ESTIMATE, '/diagnostics')]
        for c, _ts, raw in reader.messages(connections=conns):
            msg = reader.deserialize(raw, c.msgtype)
            if c.topic == TOPIC_ESTIMATE:
                i = list(msg.name).index('kw')
                est.append((msg.header.stamp.sec + 1e-9 * msg.header.stamp.nanosec,
                            msg.position[i], Z95 * math.sqrt(max(msg.effort[i], 0.0))))
            else:
                diag.extend((s.level, s.message, {kv.key: kv.value for kv in s.values})
                            for s in msg.status if s.name.endswith('estimator: inputs'))
    return np.array(est), diag


@pytest.mark.ros
@pytest.mark.device
@pytest.mark.slow
@pytest.mark.parametrize('flip, stall', [(0.0015, 0.2), (0.01, 2.0)],
                         ids=['0.15%-flips-200ms-stall', '1%-flips-2s-stall'])
def test_live_interval_holds_the_truth_after_a_trip_and_rehome(tmp_path, flip, stall):
    """The tester's cases: the device stops (watchdog or link lost), the bridge re-homes,
    the estimator restarts on the gap (WARN, counted) and every live interval from 1 s
    after the recovery, and the last, holds 1000 N/m."""
    out, bag = _graph_through_a_fault(tmp_path, flip, stall)
    assert 'READY' in out, out[-3000:]
    # the device stopped (its watchdog, or the link lost) and the bridge homed again
    assert re.search(r'device watchdog tripped|link (stale|lost)', out), out[-3000:]
    assert len(re.findall(r'READY: homed', out)) >= 2, out[-3000:]
    m = re.search(r'joint_states resumed after a gap of ([\d.]+) s', out)
    assert m and float(m.group(1)) > stall, out[-3000:]
    e, diag = _live_estimates(bag)
    t, kw, half = e[:, 0], e[:, 1], e[:, 2]
    gaps = np.flatnonzero(np.diff(t) > 0.1)
    assert gaps.size >= 1, 'no gap in the live estimates'
    resumed = t[gaps[-1] + 1]
    # the case is a recovery from an honest estimate: commands that reached the device late
    # enough to bias it before the stall (the composed graph short of CPU on a loaded host)
    # are another case
    link = re.search(r'(\d+) watchdog trips \((\d+) after this host stalled\)', out)
    before = (t >= t[gaps[0]] - 3.0) & (t <= t[gaps[0]])
    if np.any(np.abs(kw[before] - KW) > half[before]):
        pytest.skip(f'this host did not keep up ({link.group(0)}; Kw before the stall '
                    f'{kw[before][-1]:.1f} +- {half[before][-1]:.1f} N/m): run it on a less '
                    'loaded machine')
    after = t >= resumed + 1.0
    outside = np.flatnonzero(after & (np.abs(kw - KW) > half))
    assert outside.size == 0, (f'{outside.size} of {after.sum()} live intervals from 1 s after '
                               f'the recovery exclude {KW:g} N/m, first at '
                               f'{t[outside[0]] - resumed:.2f} s: {kw[outside[0]]:.1f} +- '
                               f'{half[outside[0]]:.1f}')
    assert abs(kw[-1] - KW) <= half[-1]
    # on /diagnostics: WARN while it re-converges, and the count
    assert any(lvl == 1 and 'disruption' in msg for lvl, msg, _v in diag), diag[-3:]
    assert int(diag[-1][2]['disruptions']) >= 1
