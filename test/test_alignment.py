"""SampleAligner: which slots are stepped, in which order, with which command and SVF output.

The grid here is the rig's 200 Hz with its 5 ms command delay: the command stamped one
sample earlier acts over a sample, and is final once the command of that sample has come.
"""
import subprocess
import sys

import numpy as np
import pytest

from vss_ros.alignment import AlignmentCounts, KEEP_COMMANDS, SampleAligner

RATE = 200.0
TS = 1.0 / RATE
SHIFT = 0.5 * TS - 0.005 + 1e-9      # pipeline.command_shift of the default rig
T0 = 100.0


def t(k):
    return T0 + k * TS


def z(k):
    return np.array([0.001 * k, 0.02 + 1e-4 * k, 0.01 * k])


def cmd(k):
    return np.array([1e-3 * (k + 1), -0.1 * (k + 1)])


def svf(k):
    return np.full((4, 3), 10.0 + k)


class TaggingFilter:
    """Stands in for svf.GridSvf: records the slots it is stepped on, outputs the slot."""

    def __init__(self):
        self.slots = []
        self.resets = 0

    def step(self, k, u):
        self.slots.append(k)
        return np.full((4, 3), float(k))

    def reset(self):
        self.resets += 1
        self.slots = []


def internal(**kwargs):
    f = TaggingFilter()
    return SampleAligner(RATE, SHIFT, svf_filter=f, **kwargs), f


def slots(steps):
    return [s.k for s in steps]


def command_of(step):
    """Index of the command a step used (-1: none, zeros)."""
    for k in range(-1, 100):
        if np.array_equal(step.u, cmd(k) if k >= 0 else np.zeros(2)):
            return k
    raise AssertionError(f'unknown command {step.u}')


def test_each_sample_is_stepped_when_its_command_is_final_with_the_command_before():
    a, f = internal()
    for k in range(5):
        assert a.add_sample(t(k), z(k)) == []           # waits for the command of sample k
        steps = a.add_command(t(k), cmd(k))
        assert slots(steps) == [k]
        s = steps[0]
        assert s.t == pytest.approx(t(k), abs=1e-12)
        np.testing.assert_array_equal(s.z, z(k))
        assert command_of(s) == k - 1                   # zeros for the first
        np.testing.assert_array_equal(s.svf, np.full((4, 3), float(k)))
    assert f.slots == [0, 1, 2, 3, 4]
    assert a.counts == AlignmentCounts()


def test_a_burst_of_samples_waits_for_its_commands():
    a, f = internal()
    assert all(a.add_sample(t(k), z(k)) == [] for k in range(6))
    assert f.slots == []                                # nothing stepped yet
    for k in range(6):
        steps = a.add_command(t(k), cmd(k))
        assert slots(steps) == [k] and command_of(steps[0]) == k - 1
    assert a.counts.late_command == 0


def test_commands_that_come_in_a_burst_release_the_samples_in_slot_order():
    a, _ = internal()
    for k in range(4):
        a.add_sample(t(k), z(k))
    for k in range(3):
        assert a.add_command(t(k), cmd(k), drain=False) == []      # stored only
    steps = a.add_command(t(3), cmd(3))
    assert slots(steps) == [0, 1, 2, 3]
    assert [command_of(s) for s in steps] == [-1, 0, 1, 2]


def test_without_any_command_the_wait_runs_out_once_then_samples_go_at_once():
    a, _ = internal(command_wait=10)
    assert all(a.add_sample(t(k), z(k)) == [] for k in range(10))
    steps = a.add_sample(t(10), z(10))
    assert slots(steps) == list(range(11))
    assert all(command_of(s) == -1 for s in steps)
    assert a.counts.late_command == 1
    assert slots(a.add_sample(t(11), z(11))) == [11]    # no longer waiting
    # the first command: samples wait for theirs again
    assert a.add_command(t(11), cmd(11)) == []
    assert a.add_sample(t(12), z(12)) == []
    steps = a.add_command(t(12), cmd(12))
    assert slots(steps) == [12] and command_of(steps[0]) == 11


def test_a_late_command_is_waited_for_command_wait_samples_then_the_one_before_is_used():
    a, _ = internal(command_wait=10)
    for k in range(3):
        a.add_sample(t(k), z(k))
        a.add_command(t(k), cmd(k))
    # command 3 is late: sample 3's command (2) is not known final until it comes
    assert all(a.add_sample(t(k), z(k)) == [] for k in range(3, 13))
    steps = a.add_sample(t(13), z(13))
    assert slots(steps) == [3] and command_of(steps[0]) == 2
    steps = a.add_sample(t(14), z(14))
    assert slots(steps) == [4] and command_of(steps[0]) == 2     # 3 would have been right
    assert a.counts.late_command == 2
    # command 3 comes now: too late for slot 4; slot 5's command (4) is final with command 5
    assert a.add_command(t(3), cmd(3)) == []
    assert a.add_command(t(4), cmd(4)) == []
    steps = a.add_command(t(5), cmd(5))
    assert slots(steps) == [5] and command_of(steps[0]) == 4


def test_the_command_wait_can_be_changed_between_inputs():
    a, _ = internal(command_wait=10)
    a.add_sample(t(0), z(0))
    a.add_command(t(0), cmd(0))
    assert a.add_sample(t(1), z(1)) == []
    a.command_wait = 0
    assert slots(a.add_sample(t(2), z(2))) == [1, 2]
    assert a.counts.late_command == 2


def test_a_dropped_sample_is_a_step_without_measurement_with_its_command():
    a, f = internal()
    for k in (0, 1, 2):
        a.add_sample(t(k), z(k))
        a.add_command(t(k), cmd(k))
    # sample 3 lost: the controller never saw it either, so no command 3
    assert a.add_sample(t(4), z(4)) == []
    steps = a.add_command(t(4), cmd(4))
    assert slots(steps) == [3, 4]
    gap, after = steps
    assert gap.z is None and gap.svf is None and command_of(gap) == 2
    assert gap.t == pytest.approx(t(3), abs=1e-12)
    np.testing.assert_array_equal(after.z, z(4))
    assert command_of(after) == 2
    assert f.slots == [0, 1, 2, 4]                      # the filter skips the gap
    assert a.counts.missing_samples == 1 and a.counts.missing_svf == 0


def test_a_gap_of_several_samples_is_stepped_slot_by_slot():
    a, _ = internal()
    a.add_sample(t(0), z(0))
    a.add_command(t(0), cmd(0))
    a.add_sample(t(4), z(4))
    steps = a.add_command(t(4), cmd(4))
    assert slots(steps) == [1, 2, 3, 4]
    assert [s.z is None for s in steps] == [True, True, True, False]
    assert [command_of(s) for s in steps] == [0, 0, 0, 0]
    assert a.counts.missing_samples == 3


def test_stamps_off_the_grid_go_to_the_nearest_slot():
    a = SampleAligner(RATE, SHIFT, svf_filter=TaggingFilter(), command_wait=0)
    stamps = [1.7e9, 1.7e9 + 1.4 * TS, 1.7e9 + 1.6 * TS, 1.7e9 + 3.3 * TS]
    steps = [s for ts in stamps for s in a.add_sample(ts, z(0))]
    assert slots(steps) == [0, 1, 2, 3]
    assert a.t0 == 1.7e9
    assert steps[3].t == 1.7e9 + 3 * TS                # the slot's time, not the stamp


def test_out_of_order_samples_are_stepped_in_slot_order():
    a, f = internal()
    a.add_sample(t(0), z(0))
    a.add_command(t(0), cmd(0))
    assert a.add_sample(t(2), z(2)) == []
    assert a.add_sample(t(1), z(1)) == []
    assert slots(a.add_command(t(1), cmd(1))) == [1]
    assert slots(a.add_command(t(2), cmd(2))) == [2]
    assert f.slots == [0, 1, 2]
    assert a.counts.missing_samples == 0


def test_a_sample_after_its_slot_was_stepped_is_refused():
    a, _ = internal()
    for k in range(6):
        a.add_command(t(k), cmd(k))                     # every command already in
    assert slots(a.add_sample(t(0), z(0))) == [0]
    steps = a.add_sample(t(2), z(2))                    # slot 1 is predicted at once
    assert slots(steps) == [1, 2] and steps[0].z is None
    assert a.add_sample(t(1), z(1)) == []               # too late
    assert a.add_sample(t(2), z(5)) == []               # a duplicate of a stepped slot
    assert a.counts.refused == 2 and a.counts.missing_samples == 1


def test_a_duplicate_stamp_before_its_step_replaces_the_sample():
    a, _ = internal()
    a.add_sample(t(0), z(0))
    a.add_sample(t(0), z(7))
    steps = a.add_command(t(0), cmd(0))
    assert slots(steps) == [0]
    np.testing.assert_array_equal(steps[0].z, z(7))
    assert a.counts.refused == 0


def test_non_finite_inputs_are_refused():
    a, _ = internal()
    bad = z(1)
    bad[2] = np.nan
    a.add_sample(t(0), z(0))
    a.add_command(t(0), cmd(0))
    assert a.add_sample(t(1), bad) == []
    assert a.add_command(t(1), [np.inf, 0.0]) == []
    assert a.cmd_t == [t(0)]
    a.add_sample(t(2), z(2))
    steps = a.add_command(t(2), cmd(2))
    assert slots(steps) == [1, 2] and steps[0].z is None
    assert a.counts.refused == 2 and a.counts.missing_samples == 1


def test_the_first_stamp_sets_the_grid_even_for_a_refused_sample():
    a, _ = internal(command_wait=0)
    assert a.add_sample(t(0), [np.nan, 0.0, 0.0]) == []
    assert a.t0 == t(0)
    assert slots(a.add_sample(t(1), z(1))) == [0, 1]


def test_commands_are_kept_in_stamp_order_and_taken_by_stamp():
    a, _ = internal()
    a.add_command(t(1), cmd(1), drain=False)
    a.add_command(t(0), cmd(0), drain=False)
    assert a.cmd_t == [t(0), t(1)]
    assert np.array_equal(a.command_for(t(1)), cmd(0))
    assert np.array_equal(a.command_for(t(2)), cmd(1))
    assert np.array_equal(a.command_for(t(0)), np.zeros(2))


def test_a_later_command_makes_the_earlier_slots_final():
    # commands are taken as sent in stamp order: one overtaken by its successor is missed
    a, _ = internal()
    for k in range(3):
        a.add_sample(t(k), z(k))
    a.add_command(t(0), cmd(0))
    steps = a.add_command(t(2), cmd(2))
    assert slots(steps) == [1, 2]
    assert [command_of(s) for s in steps] == [0, 0]
    assert a.add_command(t(1), cmd(1)) == []


def test_the_commands_kept_are_bounded_and_the_recent_ones_stay():
    a, _ = internal()
    for k in range(KEEP_COMMANDS + 1):
        a.add_command(k * TS, np.array([k, 0.0]), drain=False)
    assert len(a.cmd_t) == KEEP_COMMANDS // 2 + 1
    assert a.command_for(KEEP_COMMANDS * TS + 0.0025)[0] == KEEP_COMMANDS


def test_the_commands_chosen_are_the_offline_replays():
    from vss_ros.pipeline import command_index, command_shift
    from vss_ros.rig import Rig
    rig = Rig()
    rng = np.random.default_rng(3)
    n = 200
    # at random stamps around the samples', the last after them all (every command final)
    t_cmd = np.sort(T0 + np.append(rng.uniform(-0.02, n * rig.ts, 150), n * rig.ts))
    u = rng.normal(size=(t_cmd.size, 2))
    a = SampleAligner(rig.sample_rate, command_shift(rig), svf_filter=TaggingFilter())
    for tc, uc in zip(t_cmd, u):
        a.add_command(tc, uc, drain=False)
    steps = [s for k in range(n) for s in a.add_sample(T0 + k * rig.ts, z(k))]
    assert slots(steps) == list(range(n))
    index = command_index(np.array([s.t for s in steps]), t_cmd, rig)
    for s, i in zip(steps, index):
        np.testing.assert_array_equal(s.u, u[i] if i >= 0 else np.zeros(2))


# SVF outputs from add_svf (no filter) ------------------------------------------------------
def topic(**kwargs):
    a = SampleAligner(RATE, SHIFT, **kwargs)
    for k in range(30):                                 # every command final: only the SVF
        a.add_command(t(k), cmd(k), drain=False)        # outputs are waited for
    return a


def test_an_svf_output_before_or_after_its_sample_is_paired_by_stamp():
    a = topic(svf_wait=2)
    assert a.add_svf(t(0), svf(0)) == []                # before any sample: no grid yet
    assert a.add_sample(t(0), z(0)) == []               # waits for its SVF output
    steps = a.add_svf(t(0) + 0.3 * TS, svf(0))
    assert slots(steps) == [0]
    np.testing.assert_array_equal(steps[0].svf, svf(0))
    assert a.add_svf(t(1), svf(1)) == []                # before its sample
    steps = a.add_sample(t(1), z(1))
    assert slots(steps) == [1]
    np.testing.assert_array_equal(steps[0].svf, svf(1))
    assert a.counts == AlignmentCounts()


def test_a_sample_goes_without_its_svf_output_after_svf_wait_later_samples():
    a = topic(svf_wait=2)
    a.add_sample(t(0), z(0))
    assert a.add_sample(t(1), z(1)) == []
    steps = a.add_sample(t(2), z(2))
    assert slots(steps) == [0] and steps[0].svf is None
    np.testing.assert_array_equal(steps[0].z, z(0))
    assert a.counts.missing_svf == 1
    assert a.add_svf(t(0), svf(0)) == []                # too late: dropped
    assert a.counts.late_svf == 1
    steps = a.add_svf(t(2), svf(2))                     # slot 1 is still waited for
    assert steps == []
    steps = a.add_svf(t(1), svf(1))
    assert slots(steps) == [1, 2]
    np.testing.assert_array_equal(steps[1].svf, svf(2))


def test_svf_outputs_out_of_order_are_paired_with_their_samples():
    a = topic(svf_wait=5)
    for k in range(4):
        a.add_sample(t(k), z(k))
    for k in (3, 1, 2):
        assert a.add_svf(t(k), svf(k)) == []
    steps = a.add_svf(t(0), svf(0))
    assert slots(steps) == [0, 1, 2, 3]
    for s in steps:
        np.testing.assert_array_equal(s.svf, svf(s.k))


def test_a_missing_sample_does_not_wait_for_an_svf_output():
    a = topic(svf_wait=2)
    a.add_sample(t(0), z(0))
    a.add_svf(t(0), svf(0))
    steps = a.add_sample(t(2), z(2))
    assert slots(steps) == [1] and steps[0].z is None and steps[0].svf is None
    assert a.counts.missing_samples == 1 and a.counts.missing_svf == 0


def test_reset_forgets_inputs_counts_and_the_grid():
    a, f = internal(command_wait=0)
    for k in range(3):
        a.add_sample(t(k), z(k))
    a.add_command(t(5), cmd(5))
    a.add_sample(t(9), z(9))
    assert a.counts.missing_samples > 0 and a.counts.late_command > 0
    a.reset()
    assert f.resets == 2 and f.slots == []              # at construction and now
    assert a.counts == AlignmentCounts() and a.cmd_t == [] and a.t0 is None
    steps = a.add_sample(t(1), z(1))                    # before the old last: a new grid
    assert slots(steps) == [0] and command_of(steps[0]) == -1
    assert steps[0].t == t(1) and f.slots == [0]


def test_the_module_imports_no_ros_and_no_simulator():
    code = ('import sys\nimport vss_ros.alignment\n'
            "bad = [m for m in sys.modules if m.split('.')[0] in ('rclpy', 'rcl_interfaces', "
            "'sensor_msgs', 'std_msgs', 'vss_ros_sim')]\nprint(bad)\n"
            'sys.exit(1 if bad else 0)\n')
    proc = subprocess.run([sys.executable, '-c', code], capture_output=True, text=True)
    assert proc.returncode == 0, proc.stdout + proc.stderr
