"""The estimator in a world the rig file does not describe exactly (docs/model.md §1.4): a
wall that is not where the rig file says, and a wall that can only pull (the clip active in
contact)."""
import math

import numpy as np
import pytest

from vss_ros.effects import Effects
from vss_ros.estimator import EstimatorConfig, State, STATE_NAMES
from vss_ros.estimator.contact import DETECT_WINDOW
from vss_ros.pipeline import estimate
from vss_ros.profiles import Profile
from vss_ros.rig import load_rig
from vss_ros_sim.plant import simulate, Wall
from vss_ros_sim.scenarios import coverage, encoder_rig, ideal_rig, PARASITIC, time_to_2pc

R10 = encoder_rig(10, 200.0)
R14 = encoder_rig(14, 400.0)


@pytest.mark.parametrize('offset', [-0.005, 0.005])
def test_wall_found_where_it_is_not_where_the_rig_file_says(offset):
    rest = R10.wall_rest + offset
    rec = simulate(R10, 60.0, kvsa_reference=400.0, wall=Wall(1000.0, 2.0, rest),
                   profile=Profile(kind='random', seed=3), effects=PARASITIC)
    # the rig file's place, tested: rejected with the offset named, then learnt
    tested = estimate(R10, rec.t, rec.y, rec.t, rec.u, EstimatorConfig())
    assert tested.place_offset == pytest.approx(offset, abs=1e-3)
    kw, lo, hi = tested.final('kw')
    assert lo <= 1000.0 <= hi and abs(kw - 1000.0) < 30.0, (kw, lo, hi)
    res = estimate(R10, rec.t, rec.y, rec.t, rec.u, EstimatorConfig(wall_rest_std=0.01))
    kw, lo, hi = res.final('kw')
    xw, xlo, xhi = res.final('wall_rest')
    assert abs(kw - 1000.0) < 30.0 and lo <= 1000.0 <= hi, (kw, lo, hi)
    assert abs(xw - rest) < 1e-3 and xlo <= rest <= xhi, (xw, xlo, xhi)
    # contact found in the data, after the real first contact: the SVF's delay and the
    # threshold (+5 mm: 0.14 s), or a whole detector window when the wall comes before a
    # quarter second of free motion has told the noise level (-5 mm: 0.27 s in)
    t_true = rec.first_contact()
    assert 0.0 <= res.first_contact() - t_true < DETECT_WINDOW + 0.05


@pytest.mark.parametrize('offset, seed', [(0.001, 3), (-0.001, 5)])
def test_wall_found_at_14_bit_gives_kw_dw_as_if_its_place_were_known(offset, seed):
    """At 14 bit the position found in the data costs Kw, Dw next to nothing: Kw within
    0.2 %, Dw's interval holding the truth from half a second after the contact on.
    Before, the position kept a random walk in contact and Dw drifted (3.7 and 4.6
    for 2 here, the interval holding the truth 0 and 25 % of that time)."""
    rest = R14.wall_rest + offset
    rec = simulate(R14, 40.0, kvsa_reference=400.0, wall=Wall(1000.0, 2.0, rest),
                   profile=Profile(kind='random', seed=seed), effects=None)
    res = estimate(R14, rec.t, rec.y, rec.t, rec.u, EstimatorConfig(wall_rest_std=0.01))
    kw, lo, hi = res.final('kw')
    dw, dlo, dhi = res.final('dw')
    xw, xlo, xhi = res.final('wall_rest')
    assert abs(kw - 1000.0) < 2.0 and lo <= 1000.0 <= hi, (kw, lo, hi)
    assert dlo <= 2.0 <= dhi and dhi - dlo < 2.0, (dw, dlo, dhi)
    assert abs(xw - rest) < 5e-5 and xlo <= rest <= xhi, (xw, xlo, xhi)
    # from half a second after the contact (the wall place's walk decaying over 2 s, stop
    # 19: 86 and 84 %; the walk looked like damping)
    late = rec.t > res.first_contact() + 0.5
    assert coverage(res.dw[late], res.var[late, State.DW], 2.0) > 0.9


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
    # and honest: with the linearised spring torque and Kvsa read at the total deflection
    # the estimate ended 13 sd low in Dw (498.05 +- 0.15) and 1.6 sd in Kw
    kw, sd_kw = res.kw[-1], math.sqrt(res.var[-1, State.KW])
    dw, sd_dw = res.dw[-1], math.sqrt(res.var[-1, State.DW])
    assert abs(kw - 1000.0) < 2.0 * sd_kw and abs(dw - 500.0) < 4.0 * sd_dw, (kw, sd_kw,
                                                                            dw, sd_dw)
    # what the clip costs unmodelled: a wall chased up and down by the innovations
    late = rec.t > 5.0
    assert np.abs(res.kw[late] - 1000.0).max() < 10.0
    two_sided = estimate(R14, rec.t, rec.y, rec.t, rec.u,
                         EstimatorConfig(unilateral_wall=False))
    assert np.abs(two_sided.kw[late] - 1000.0).max() > 500.0
    assert abs(two_sided.final('dw')[0] - 500.0) > 50.0


def test_stiffer_wall_is_counted_as_a_change_wherever_in_the_motion_it_comes():
    """The live graph's case (the rig file's rig, its 0.5 Hz sine, 200 -> 1000 N/m): the
    change is counted in ``wall_changes`` wherever in the sine's period it comes (the step
    times spread over one period)."""
    rig = load_rig()                # the bundled rig file, as plant_sim runs it
    for tc in (16.93, 16.953, 24.883, 20.0, 20.4, 20.8, 21.2, 21.6):
        rec = simulate(rig, tc + 3.0, wall=[(0.0, Wall(200.0, 2.0)), (tc, Wall(1000.0, 2.0))])
        res = estimate(rig, rec.t, rec.y, rec.t, rec.u)
        starts = res.restarts()
        # counted once its odds held for the bank's spacing (glr.GLR_SPACING) after it
        assert starts.size == 1 and tc < starts[0] < tc + 1.0, (tc, starts)
        late = rec.t > tc + 2.5
        assert np.all(np.abs(res.kw[late] - 1000.0) < 60.0), tc


@pytest.mark.parametrize('seed, t_change', [(27, 12.42), (31, 6.06)])
def test_softer_wall_held_deep_and_still_is_detected(seed, t_change):
    """10 bit, 1000 -> 200 N/m while the motion holds the wall deep and nearly still: the
    torque residual is about the change test's bound and dipped inside it every few
    samples. Undetected, Kw drifted to 794 +- 22 and 597 +- 31 N/m with intervals beside
    the truth (a confident wrong value); now the run holds beyond 3/4 of the bound."""
    rec = simulate(R10, t_change + 4.0, kvsa_reference=400.0,
                   wall=[(0.0, Wall(1000.0, 2.0)), (t_change, Wall(200.0, 2.0))],
                   profile=Profile(kind='random', seed=seed), effects=PARASITIC)
    res = estimate(R10, rec.t, rec.y, rec.t, rec.u)
    starts = res.restarts()
    assert starts.size == 1 and t_change < starts[0] < t_change + 0.5, starts
    after = rec.t > t_change + 0.5
    assert coverage(res.kw[after], res.var[after, State.KW], 200.0) > 0.9
    assert abs(res.kw[-1] - 200.0) < 30.0


def test_stiffness_step_in_contact_is_detected_and_relearnt():
    walls = [(0.0, Wall(200.0, 2.0)), (20.0, Wall(1000.0, 2.0))]
    rec = simulate(R10, 32.0, kvsa_reference=400.0, wall=walls,
                   profile=Profile(kind='random', seed=3), effects=PARASITIC)
    res = estimate(R10, rec.t, rec.y, rec.t, rec.u, EstimatorConfig())
    changes = res.restarts()
    assert changes.size == 1 and 20.0 < changes[0] < 20.8, changes
    # learnt afresh from where the change came: the damping is not bent by it (restarted in
    # place, Dw ended at 6-44 N s/m for a true 2 with an interval excluding it)
    dw, low, high = res.final('dw')
    assert low <= 2.0 <= high and abs(dw - 2.0) < 5.0, (dw, low, high)
    # 2 s after the change within 6 % (the issue asks 2 %: not reached on this motion,
    # benchmarks/tracking.py), within 2 % at the end, and honest from 0.5 s after it
    assert np.all(np.abs(res.kw[rec.t > 22.0] - 1000.0) < 60.0)
    assert abs(res.kw[-1] - 1000.0) < 20.0
    late = rec.t > 20.5
    assert coverage(res.kw[late], res.var[late, State.KW], 1000.0) > 0.9
    # the same motion on an unchanging wall: no change seen, no accuracy lost
    still = simulate(R10, 32.0, kvsa_reference=400.0, wall=Wall(1000.0, 2.0),
                     profile=Profile(kind='random', seed=3), effects=PARASITIC)
    res = estimate(R10, still.t, still.y, still.t, still.u, EstimatorConfig())
    assert res.restarts().size == 0
    assert abs(res.kw[-1] - 1000.0) < 10.0


@pytest.mark.parametrize('seed, t_change', [(3, 20.0), (11, 30.0)])
def test_damping_step_at_14_bit_is_detected(seed, t_change):
    # seed 11 at 30 s, a slow motion: the step's residual (about 2 % of the wall torque,
    # changing sign with the velocity) stayed under a floor of 0.5 % of the wall torque
    # times 4 and was learnt as noise: Dw crept to 39 by 60 s, Kw covered 46 % of the time
    walls = [(0.0, Wall(1000.0, 2.0)), (t_change, Wall(1000.0, 50.0))]
    rec = simulate(R14, t_change + 10.0, kvsa_reference=400.0, wall=walls,
                   profile=Profile(kind='random', seed=seed))
    res = estimate(R14, rec.t, rec.y, rec.t, rec.u, EstimatorConfig())
    changes = res.restarts()
    assert changes.size == 1 and t_change < changes[0] < t_change + 1.0, changes
    dw, low, high = res.final('dw')
    assert low <= 50.0 <= high and dw == pytest.approx(50.0, rel=0.05), (dw, low, high)
    assert res.final('kw')[0] == pytest.approx(1000.0, rel=0.005)


def test_width_set_to_zero_live_puts_the_rig_file_wall_back_in_the_model():
    from vss_ros.estimator import Estimator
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


def test_fresh_start_on_a_soft_wall_does_not_lock_at_kw_zero():
    # this motion's first contact, taken by Dw alone, held Kw at its bound 0 with Dw 600 +- 1.5
    # (the projection onto Kw >= 0 now moves Dw along the covariance as well)
    rec = simulate(R14, 10.0, kvsa_reference=400.0, wall=Wall(200.0, 2.0),
                   profile=Profile(kind='random', seed=4))
    res = estimate(R14, rec.t, rec.y, rec.t, rec.u, EstimatorConfig())
    t0 = res.first_contact()
    assert np.all(np.abs(res.kw[rec.t > t0 + 1.0] - 200.0) < 4.0)
    assert abs(res.final('dw')[0] - 2.0) < 2.0


def test_softer_wall_at_14_bit_is_learnt_at_once_and_honestly():
    # 1000 -> 200 N/m in contact: the output innovations fade Kw, Dw (the old path took 4.6 s,
    # its interval holding the truth 84 % of the time, with Dw 480 +- 7 on the way)
    walls = [(0.0, Wall(1000.0, 2.0)), (10.0, Wall(200.0, 2.0))]
    rec = simulate(R14, 20.0, kvsa_reference=400.0, wall=walls,
                   profile=Profile(kind='random', seed=4))
    res = estimate(R14, rec.t, rec.y, rec.t, rec.u, EstimatorConfig())
    assert np.all(np.abs(res.kw[rec.t > 11.0] - 200.0) < 4.0)
    late = rec.t > 10.5
    assert coverage(res.kw[late], res.var[late, State.KW], 200.0) > 0.95
    assert res.restarts()[res.restarts() > 9.0].size >= 1      # the change is reported


def test_softer_wall_at_10_bit_is_learnt_from_where_it_changed():
    # re-learnt from one SVF delay before the residual's run (a few samples before the step
    # on this motion), the old wall's samples left Dw at 64.6 +- 20 N s/m for a true 2
    walls = [(0.0, Wall(1000.0, 2.0)), (30.0, Wall(200.0, 2.0))]
    rec = simulate(R10, 60.0, kvsa_reference=400.0, wall=walls,
                   profile=Profile(kind='random', seed=10), effects=PARASITIC)
    res = estimate(R10, rec.t, rec.y, rec.t, rec.u, EstimatorConfig())
    assert np.all((res.restarts() > 30.0) & (res.restarts() < 30.4)), res.restarts()
    dw, low, high = res.final('dw')
    assert low <= 2.0 <= high and abs(dw - 2.0) < 3.0, (dw, low, high)
    kw, low, high = res.final('kw')
    assert low <= 200.0 <= high and abs(kw - 200.0) < 6.0, (kw, low, high)
    late = rec.t > 30.5
    assert coverage(res.dw[late], res.var[late, State.DW], 2.0) > 0.9


def _wall_gone_and_back(seed):
    """10 bit: a 1000 N/m wall gone from 30 to 31 s, then a 200 N/m one (recording, estimate)."""
    walls = [(0.0, Wall(1000.0, 2.0)), (30.0, Wall(1000.0, 2.0, 1.0)),
             (31.0, Wall(200.0, 2.0))]
    rec = simulate(R10, 60.0, kvsa_reference=400.0, wall=walls,
                   profile=Profile(kind='random', seed=seed), effects=PARASITIC)
    return rec, estimate(R10, rec.t, rec.y, rec.t, rec.u, EstimatorConfig())


def test_wall_gone_then_a_new_one_at_10_bit_is_learnt_as_a_new_wall():
    # a second without a wall: the estimate becomes sure of Kw = 0; a 200 N/m wall that comes
    # back is 2 RMS of torque residual at 10 bit, too little for the change test, and was
    # learnt at the process noise's pace (Kw 79 after 29 s) until a wall not seen for
    # relearn_after went out of the model: its return is found in the torque (6 free-motion
    # RMS) and learnt afresh
    rec, res = _wall_gone_and_back(seed=7)
    after = res.restarts()[res.restarts() > 29.0]
    assert after.size == 2 and 31.0 < after[1] < 31.4, after   # gone at 30, back at 31
    assert abs(res.final('kw')[0] - 200.0) < 10.0
    late = rec.t > 31.5
    assert coverage(res.kw[late], res.var[late, State.KW], 200.0) > 0.9


def test_returning_wall_is_learnt_as_fast_as_a_fresh_start_on_the_same_samples():
    # the wall back at 31 s under a lever that kept moving sets it ringing; the filter,
    # sure of the rate the old wall gave, did not follow (rate near 0 for +-1 rad/s), took
    # Dw as 16 +- 10 N s/m for 2 and Kw 15.2 s to stay within 2 % (a fresh start at 31 s on
    # the same samples: 6.9 s)
    rec, res = _wall_gone_and_back(seed=3)
    k = int(round(31.0 * R10.sample_rate))
    fresh = estimate(R10, rec.t[k:], rec.y[k:], rec.t[k:], rec.u[k:], EstimatorConfig())
    after = rec.t >= 31.0
    relearnt = time_to_2pc(rec.t[after], res.kw[after], 200.0, 31.0, R10.ts)
    assert relearnt <= time_to_2pc(rec.t[k:], fresh.kw, 200.0, 31.0, R10.ts) + 1.0, relearnt
    i = np.searchsorted(rec.t, 31.5)
    assert abs(res.dw[i] - 2.0) < 1.96 * math.sqrt(res.var[i, State.DW]) < 10.0



@pytest.mark.parametrize('bits, rate, effects, seeds, tol', [
    (12, 200.0, PARASITIC, (3, 4), 0.05), (14, 400.0, None, (4, 8), 0.02)])
def test_wall_gone_then_a_new_one_with_its_place_learnt_is_a_jump_from_no_wall(
        bits, rate, effects, seeds, tol):
    """The 1000 N/m wall gone at 30 s is learnt afresh as no wall (Kw 0 +- 3-5 N/m) and a
    200 N/m one comes at the same place at 31 s, before the absence test called the old one
    gone. The change bank tests a jump against a wall not seen (its warm-up is for a wall
    being learnt): the new wall is learnt afresh from where it came, Kw within ``tol`` and
    its interval holding 200 from 2 s after. While the bank waited, the filter, sure of
    Kw ~ 0, moved the learnt place 11-15 mm instead: Kw 110 at the place's clip, 30 % off
    and covered 0 % for 15 s."""
    walls = [(0.0, Wall(1000.0, 2.0)), (30.0, Wall(1000.0, 2.0, 1.0)),
             (31.0, Wall(200.0, 2.0))]
    rig = encoder_rig(bits, rate)
    for seed in seeds:
        rec = simulate(rig, 40.0, kvsa_reference=400.0, wall=walls,
                       profile=Profile(kind='random', seed=seed), effects=effects)
        res = estimate(rig, rec.t, rec.y, rec.t, rec.u, EstimatorConfig(wall_rest_std=0.005))
        back = res.restarts()[res.restarts() > 31.0]
        assert back.size >= 1 and back[0] < 31.4, (seed, back)
        late = rec.t >= 33.0
        err = np.abs(res.kw[late] / 200.0 - 1.0)
        assert err.max() < tol, (seed, err.max())
        assert coverage(res.kw[late], res.var[late, State.KW], 200.0) > 0.9, seed



def test_wall_gone_then_back_at_its_learnt_place_at_10_bit_is_its_return():
    """At 10 bit the absence test calls the lost 1000 N/m wall gone first, and the contact
    detector finds the 200 N/m one at its place with the lever already beyond it: the return
    of the gone wall, learnt afresh from where it came with its learnt place kept. Placed by
    the hinge fit instead (its window holding the free samples at the same depths) this
    motion started at Kw 45 +- 99, Dw 157 +- 18 for 2, 36 % off at 2 s after."""
    walls = [(0.0, Wall(1000.0, 2.0)), (30.0, Wall(1000.0, 2.0, 1.0)),
             (31.0, Wall(200.0, 2.0))]
    rec = simulate(R10, 40.0, kvsa_reference=400.0, wall=walls,
                   profile=Profile(kind='random', seed=4), effects=PARASITIC)
    res = estimate(R10, rec.t, rec.y, rec.t, rec.u, EstimatorConfig(wall_rest_std=0.005))
    back = res.restarts()[res.restarts() > 31.0]
    assert back.size == 1 and back[0] < 31.4, back
    late = rec.t >= 33.0
    assert np.all(np.abs(res.kw[late] / 200.0 - 1.0) < 0.08), res.kw[late].min()
    assert coverage(res.kw[late], res.var[late, State.KW], 200.0) > 0.9
    assert np.all(res.dw[late] < 10.0), res.dw[late].max()


UNKNOWN = EstimatorConfig(wall_rest_std=0.01)


def _z(res, i, truth):
    """Kw's error at sample ``i`` in its own standard deviations."""
    return (res.x[i, State.KW] - truth) / math.sqrt(res.var[i, State.KW])


def test_brisk_motion_against_a_stiff_damper_leaves_the_walls_place_and_kw_unbiased():
    """A 1 kHz recording of a brisk multisine (1.8 Hz) against Kw 481 N/m, Dw 108 N s/m,
    the position unknown, on the ideal rig: the estimate holds the truth at 30 s whatever
    the sub-steps. Before, the filter's symplectic Euler put the damping force a
    sub-step off the position's, read as stiffness: Kw +1.1 %, xw0 +0.19 mm, 7-8 sd off
    (the plant's own first-order damping added +0.6 % of that)."""
    rig = ideal_rig(1000.0)
    rec = simulate(rig, 30.0, kvsa_reference=466.0, wall=Wall(481.2, 108.1),
                   profile=Profile(kind='multisine', frequency=1.77, amplitude=0.065,
                                   center=0.174))
    kws = []
    for nsub in (4, 16):
        res = estimate(rig, rec.t, rec.y, rec.t, rec.u, UNKNOWN.replace(n_substeps=nsub))
        assert abs(_z(res, -1, 481.2)) < 2.5, (nsub, res.x[-1, State.KW], res.var[-1, State.KW])
        xz = (res.x[-1, State.WALL_REST] - rig.wall_rest) / math.sqrt(res.var[-1, State.WALL_REST])
        assert abs(xz) < 2.5, (nsub, res.x[-1, State.WALL_REST])
        kws.append(res.x[-1, State.KW])
    assert abs(kws[0] - kws[1]) < 1e-3 * 481.2


@pytest.mark.parametrize('rig', [ideal_rig(400.0), R14], ids=['ideal', '14bit'])
def test_brisk_motion_through_the_drives_lag_leaves_the_walls_place_and_kw_unbiased(rig):
    """A 3.7 Hz multisine at 400 Hz against Kw 378 N/m, the position unknown: Kw and the
    wall's place hold the truth at 20 s. Before, the filter moved the motors at
    the interval's mean velocity for every sub-step, a chord of the lagging drives' path;
    the spring torque's error, in phase with the acceleration, read as a softer, nearer
    wall: Kw -2.8 % and -2.0 %, xw0 -0.36 and -0.22 mm, 15 and 9 sd off."""
    rec = simulate(rig, 20.0, kvsa_reference=442.0, wall=Wall(377.7, 3.9),
                   profile=Profile(kind='multisine', frequency=3.71, amplitude=0.055,
                                   center=0.141, seed=90))
    res = estimate(rig, rec.t, rec.y, rec.t, rec.u, UNKNOWN)
    assert abs(_z(res, -1, 377.7)) < 2.0, (res.x[-1, State.KW], res.var[-1, State.KW])
    assert abs(res.x[-1, State.KW] / 377.7 - 1.0) < 0.002
    xz = (res.x[-1, State.WALL_REST] - rig.wall_rest) / math.sqrt(res.var[-1, State.WALL_REST])
    xw = res.x[-1, State.WALL_REST]
    assert abs(xz) < 2.0 and abs(xw - rig.wall_rest) < 2e-5, xw


def test_stiff_wall_at_12_bit_with_its_place_unknown_is_learnt_honestly():
    """A 3810 N/m wall at 12 bit, the position unknown: Kw's interval holds the truth from
    the first second on. Before, the linearised filter took the contact's onset as
    knowing the position (the force is bilinear in Kw and xw0), moved it 6 mm the wrong way
    with Dw 600 for 4.6 and still had Kw 3.6 % off at 7 sd after 30 s."""
    rig = encoder_rig(12, 400.0)
    rec = simulate(rig, 30.0, kvsa_reference=583.1, wall=Wall(3810.6, 4.58),
                   profile=Profile(kind='random', seed=11, frequency=0.576, amplitude=0.0548,
                                   center=0.163), effects=PARASITIC)
    res = estimate(rig, rec.t, rec.y, rec.t, rec.u, UNKNOWN)
    t0 = res.first_contact()
    for t in (t0 + 1.0, 10.0, 29.99):
        i = int(round(t * rig.sample_rate))
        assert abs(_z(res, i, 3810.6)) < 2.5, (t, res.x[i, State.KW],
                                               math.sqrt(res.var[i, State.KW]))
    assert abs(res.x[-1, State.KW] / 3810.6 - 1.0) < 0.01


def test_contact_that_comes_slowly_in_the_first_window_is_found():
    """The contact 0.33 s into a 10-bit recording, its torque rising slowly through the
    detector's first window: found, and Kw learnt. Before, that torque entered the
    free-motion noise it was judged by (RMS 0.48 Nm for 0.10), the threshold was never
    crossed, and no wall was found in 30 s."""
    rig = encoder_rig(10, 400.0)
    rest = rig.wall_rest + 0.00055
    rec = simulate(rig, 30.0, kvsa_reference=434.0, wall=Wall(404.4, 52.5, rest),
                   profile=Profile(kind='sine', frequency=0.5, amplitude=0.072, center=0.144))
    t_true = rec.first_contact()
    res = estimate(rig, rec.t, rec.y, rec.t, rec.u, UNKNOWN)
    assert res.first_contact() is not None and res.first_contact() - t_true < 0.25
    kw, lo, hi = res.final('kw')
    assert abs(kw / 404.4 - 1.0) < 0.05 and lo <= 404.4 <= hi, (kw, lo, hi)


def test_quantisation_bump_in_free_motion_is_not_taken_for_a_contact():
    """A 12-bit recording whose free motion carries a 0.061 Nm quantisation bump before the
    contact: the contact is found after it comes, not on the bump. The free noise's negative
    half (a slowly rising contact's remedy) is consulted only once a whole window went by
    without a contact: consulted from the start its lower level let the bump through 0.21 s
    before the wall (and Kw's interval then held the truth 14 % of the time)."""
    rig = encoder_rig(12, 400.0)
    rec = simulate(rig, 10.0, kvsa_reference=252.8, wall=Wall(2419.7, 1.34),
                   profile=Profile(kind='sine', frequency=1.6287, amplitude=0.06206,
                                   center=0.12232), effects=PARASITIC)
    t_true = rec.first_contact()
    res = estimate(rig, rec.t, rec.y, rec.t, rec.u, UNKNOWN)
    assert 0.0 <= res.first_contact() - t_true < 0.1, (res.first_contact(), t_true)


def test_parked_pivots_quantisation_is_one_error_not_white_noise():
    """The pivot parked at Kvsa 400 reads 0.4 of a step off for the whole recording, the
    Kvsa reading 0.07 % low and Kw, Dw with it. Taken as white noise that
    error averaged away: on a 24-bit output encoder Dw ended 499.77 +- 0.08 for 500 and its
    interval held the truth 14 % of the time."""
    rig = encoder_rig(24, 400.0)
    rec = simulate(rig, 20.0, kvsa_reference=400.0, wall=Wall(1000.0, 500.0),
                   profile=Profile(frequency=2.5, amplitude=0.08), effects=None)
    q1 = rec.truth[rec.t > 5.0, 2]
    assert np.ptp(q1) < 0.5 * rig.q1_resolution           # parked within a step
    res = estimate(rig, rec.t, rec.y, rec.t, rec.u)
    late = rec.t > res.first_contact() + 0.5
    for j, true in ((State.DW, 500.0), (State.KW, 1000.0), (State.KVSA, rec.truth[late, 6])):
        assert coverage(res.x[late, j], res.var[late, j], true) > 0.9, STATE_NAMES[j]
    # the error the filter holds for it: one draw of a step's quantisation, kept all along
    # (never renewed while parked; the dynamics tell a little about it)
    qe_sd = np.sqrt(res.var[late, State.Q1_ERROR]) / (rig.q1_resolution / math.sqrt(12.0))
    assert np.all((qe_sd > 0.8) & (qe_sd <= 1.0)) and np.all(np.diff(qe_sd) <= 1e-9)


def _offset_wall(rig, offset, seed, duration=60.0, effects=PARASITIC):
    """A 1000 N/m wall ``offset`` [m] beyond the rig file's, random motion ``seed``, estimated
    with the place unknown (width 10 mm): (its rest position [m], the estimate)."""
    rest = rig.wall_rest + offset
    rec = simulate(rig, duration, kvsa_reference=400.0, wall=Wall(1000.0, 2.0, rest),
                   profile=Profile(kind='random', seed=seed), effects=effects)
    return rest, estimate(rig, rec.t, rec.y, rec.t, rec.u, UNKNOWN)


def test_first_contact_does_not_move_the_wall_on_the_readings_noise():
    """Just after a contact is found Kw is still +-3000 N/m wide, and the place acts on the
    force only through Kw: learnt then, it moved on the output reading's noise, 1.4 mm far
    on average 0.3 s after the contact at 14 bit (with an exact reading it does not move),
    and at 10 bit the slow information kept a third of that for a minute, Kw +0.8 % with
    it. The place is learnt once Kw is known to a third (``estimator.update.PLACE_HOLD_Z``)."""
    rig = encoder_rig(14, 200.0)
    place, kw_err = [], []
    for offset in (-0.005, -0.001, 0.001, 0.005):
        for seed in (3, 4, 5):
            rest, res = _offset_wall(rig, offset, seed, 3.0, effects=None)
            k = np.searchsorted(res.t, res.first_contact()) + int(0.3 * rig.sample_rate)
            place.append(res.x[k, State.WALL_REST] - rest)
            _, res = _offset_wall(R10, offset, seed)
            kw_err.append(res.kw[-1] / 1000.0 - 1.0)
    assert abs(np.mean(place)) < 0.6e-3, np.round(1e3 * np.array(place), 2)
    assert abs(np.mean(kw_err)) < 0.004, np.round(1e2 * np.array(kw_err), 2)


def test_a_wall_found_lightly_touched_is_learnt_at_11_bit():
    """A recording an earlier filter got wrong (11 bit, a wall 5 mm beyond the rig file's,
    found 0.93 mm in with the free motion's own torque rising along the window): the hinge
    found no kink, the place stayed at its prior, 10 +- 10 mm, and held until Kw was known
    to a third it deadlocked: Kw 392 N/m at 60 s for 1000 (Dw 40 +- 5 for 2). Now the
    hinge is fitted on the free motion's torque (``estimator.hinge.hinge_fit``), and a place the
    detector cannot fit is learnt from the first sample (``Mem.PLACE_FREE``)."""
    rest, res = _offset_wall(encoder_rig(11, 200.0), 0.005, seed=4)
    kw, lo, hi = res.final('kw')
    assert abs(kw / 1000.0 - 1.0) < 0.01 and lo <= 1000.0 <= hi, (kw, lo, hi)
    dw, dlo, dhi = res.final('dw')
    assert dlo <= 2.0 <= dhi, (dw, dlo, dhi)
    xw, xlo, xhi = res.final('wall_rest')
    assert abs(xw - rest) < 0.5e-3 and xlo <= rest <= xhi, (xw, xlo, xhi)


def test_a_light_first_touch_is_fitted_above_the_free_motions_own_torque():
    """A contact found 0.6-0.9 mm into the wall (11 and 12 bit: the threshold is low), in a
    window whose free motion carries its own torque (here the belt's and the frame's
    damping, not in the model): at 12 bit it was fitted as a 22 N/m wall 8.7 mm short of
    the true one, and Kw ended 2.8 % low, outside its interval (with a free-motion damping
    term in the fit instead, the 11-bit one 18.8 mm short, Kw -46 %). The hinge that does
    make the contact the detector found is the one on the free motion's torque."""
    for bits in (11, 12):
        rest, res = _offset_wall(encoder_rig(bits, 200.0), 0.001, seed=8)
        k = np.searchsorted(res.t, res.first_contact()) + 2
        xw = res.x[k, State.WALL_REST]
        assert abs(xw - rest) < 1.5e-3, (bits, xw, rest)
        kw, lo, hi = res.final('kw')
        assert abs(kw / 1000.0 - 1.0) < 0.01 and lo <= 1000.0 <= hi, (bits, kw, lo, hi)


def _stiffer_at_30_s(bits, seed, duration):
    """200 -> 1000 N/m at 30 s while in contact, the 200 Hz rig's output encoder ``bits``,
    random motion ``seed``: (recording, estimate)."""
    rig = encoder_rig(bits, 200.0)
    rec = simulate(rig, duration, kvsa_reference=400.0,
                   wall=[(0.0, Wall(200.0, 2.0)), (30.0, Wall(1000.0, 2.0))],
                   profile=Profile(kind='random', seed=seed), effects=PARASITIC)
    return rec, estimate(rig, rec.t, rec.y, rec.t, rec.u, EstimatorConfig())


def test_a_change_is_learnt_afresh_from_where_it_came():
    """A stiffer wall at 11 bit and a 200 N/m wall back 1 s after a loss at 10 bit are each
    learnt afresh from the sample the change came at: Dw's interval holds the truth from
    0.5 s after (the lever's ringing, some 27 Hz, is not taken for damping; 475 +- 47 N s/m
    for 2 when the change was only counted), Kw within 1 % at the end."""
    rec, res = _stiffer_at_30_s(11, seed=11, duration=40.0)
    changes = res.restarts()
    assert changes.size == 1 and 30.0 <= changes[0] < 30.3, changes
    late = rec.t > 30.5
    assert coverage(res.dw[late], res.var[late, State.DW], 2.0) > 0.9
    assert np.all(res.dw[rec.t > 31.0] < 20.0), res.dw[rec.t > 31.0].max()
    assert abs(res.kw[-1] / 1000.0 - 1.0) < 0.01
    rec, res = _wall_gone_and_back(seed=9)
    after = res.restarts()[res.restarts() > 29.0]
    assert after.size == 2 and 31.0 < after[1] < 31.4, after
    late = rec.t > 31.5
    assert coverage(res.kw[late], res.var[late, State.KW], 200.0) > 0.9


def test_a_wall_relearnt_at_a_change_is_not_thrown_by_the_lever_ringing():
    """A wall learnt afresh from kw0, dw0 at a 12-bit 200 -> 1000 N/m step: the lever rings
    (some 27 Hz, 7 samples a period at 200 Hz) while Kw is still wide; Dw stays below 20 N s/m
    for 2 with an interval that holds it, and Kw within 2 %, from 0.5 s after the step."""
    for seed in (9, 11):
        rec, res = _stiffer_at_30_s(12, seed, duration=34.0)
        late = rec.t > 30.5
        assert np.all(res.dw[late] < 20.0), (seed, res.dw[late].max())
        assert coverage(res.dw[late], res.var[late, State.DW], 2.0) > 0.9, seed
        assert np.all(np.abs(res.kw[late] / 1000.0 - 1.0) < 0.02), seed


def test_more_unmodelled_torque_than_assumed_is_learnt_not_taken_for_a_changing_wall():
    """A rig with three times the unmodelled torque ``torque_noise`` assumes (6 mNm/sqrt(Hz),
    14 bit, 200 Hz): the output innovations say so (NIS about 2.5), the filter raises its
    torque noise, and the wall stays one wall, learnt honestly. With the torque noise as
    given the filter was sure of too little noise, its fading read the innovations as a
    changing wall, and at 35 s Kw ran away (11200 N/m, then 250 for 1000; Dw 9000); since
    the change test's average and the weak wall kept it no longer runs away but
    ends sure of the wrong wall (994.7 [991.1, 998.3], covered 73 % of the time)."""
    rig = encoder_rig(14, 200.0)
    rec = simulate(rig, 60.0, kvsa_reference=400.0, wall=Wall(1000.0, 2.0),
                   profile=Profile(kind='random', seed=3),
                   effects=Effects(torque_disturbance=0.006))
    res = estimate(rig, rec.t, rec.y, rec.t, rec.u, EstimatorConfig())
    kw, lo, hi = res.final('kw')
    assert abs(kw - 1000.0) < 5.0 and lo <= 1000.0 <= hi, (kw, lo, hi)
    assert res.restarts().size <= 1, res.restarts()
    late = rec.t > 10.0
    assert coverage(res.kw[late], res.var[late, State.KW], 1000.0) > 0.8
    assert 0.5 < res.dw[-1] < 4.0, res.dw[-1]

