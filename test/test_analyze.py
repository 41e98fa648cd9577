"""vss analyze finds an effect hidden in the data (the cause is drawn at random, seeded).

The generator (``vss_ros_sim.hidden``) picks the magnitude, profile and wall, simulates
recordings at Kvsa 200, 400, 800 and writes bags holding only what a rig recording holds;
the test then runs ``vss analyze`` as a user would and checks the JSON.
"""
from dataclasses import replace
import json
import os
from pathlib import Path
import subprocess
import sys

import numpy as np
import pytest

from vss_ros.rig import config_path, load_rig
from vss_ros_sim.hidden import CAUSES, draw, write_bags

ROOT = Path(__file__).resolve().parent.parent
pytestmark = [pytest.mark.accuracy, pytest.mark.slow]


def vss_analyze(bags, out, *extra, rig=None):
    args = [sys.executable, '-m', 'vss_ros.apps.cli', 'analyze', *map(str, bags), '--json',
            str(out), *map(str, extra)]
    if rig:
        args += ['--rig', str(rig)]
    proc = subprocess.run(args, capture_output=True, text=True, timeout=600,
                          env=dict(os.environ, PYTHONPATH=str(ROOT)))
    assert proc.returncode == 0, proc.stdout + proc.stderr
    return json.loads(Path(out).read_text()), proc.stdout


def check(case, j):
    if case.cause == 'out_of_catalogue':
        assert j['cause'] in ('unexplained', 'none'), case.describe()
        return
    assert j['cause'] == case.cause, f'{case.describe()}: named {j["cause"]}'
    if case.key:
        got = j['parameters'][case.key]
        assert got == pytest.approx(case.value, rel=0.25), case.describe()
        assert j['gain']['residual_rms_reduction'] > 0.0
        assert j['residual_rms']['extended'] < j['residual_rms']['nominal']


@pytest.mark.parametrize('index', range(len(CAUSES)))
def test_hidden_effect_is_named_at_10_bit(tmp_path, index):
    rig = load_rig()
    cause = CAUSES[index]
    case = draw(7000 + index, rig, cause=cause)
    bags = write_bags(case, rig, tmp_path, duration=30.0)
    j, _ = vss_analyze(bags, tmp_path / 'out.json')
    check(case, j)
    assert 0.0 <= j['confidence'] <= 1.0


@pytest.mark.parametrize('cause', ['none', 'backlash'])
def test_an_unmodelled_torque_is_not_named_a_cause_and_does_not_hide_one(tmp_path, cause):
    """A rig whose output feels a white torque (6 mNm/sqrt(Hz), three times the
    estimator's ``torque_noise``): no catalogue cause for it, and the backlash behind it
    still named with its width."""
    rig = load_rig()
    case = draw(7001, rig, cause=cause)
    case = replace(case, effects=replace(case.effects, torque_disturbance=0.006))
    bags = write_bags(case, rig, tmp_path, duration=30.0)
    j, _ = vss_analyze(bags, tmp_path / 'out.json')
    check(case, j)


@pytest.mark.parametrize('cause', ['backlash', 'sensor_delay', 'none'])
def test_smaller_effects_are_found_with_a_14_bit_rig(tmp_path, cause):
    rig_file = config_path('vsaut2_14bit.yaml')
    rig = load_rig(rig_file)
    case = draw(8100 + CAUSES.index(cause), rig, cause=cause)
    if case.key:  # well below one 10-bit step
        assert case.value < {'width': 4.0 * 2 * 3.1416 / 1024, 'delay': 0.015}[case.key]
    bags = write_bags(case, rig, tmp_path, duration=20.0)
    j, _ = vss_analyze(bags, tmp_path / 'out.json', rig=rig_file)
    check(case, j)


def test_known_wall_shows_the_kvsa_dependence_and_the_extended_estimator_removes_it(tmp_path):
    rig = load_rig()
    case = draw(9001, rig, cause='backlash')
    bags = write_bags(case, rig, tmp_path, duration=30.0)
    kw = case.wall.stiffness
    j, out = vss_analyze(bags, tmp_path / 'out.json', '--wall-stiffness', kw,
                         '--report', tmp_path / 'report')
    check(case, j)
    per = j['per_recording']
    nominal = [p['kw_nominal'] for p in per]
    assert nominal[0] < nominal[1] < nominal[2]  # Kw grows with Kvsa, as on the real rig
    simulated = [p['kw_simulated'] for p in per]  # ... and not in the nominal simulation
    assert max(simulated) - min(simulated) < 0.2 * (nominal[2] - nominal[0])
    assert j['gain']['kw_error_extended'] < 0.5 * j['gain']['kw_error_nominal']
    assert 'cause: backlash' in out
    page = (tmp_path / 'report' / 'index.html').read_text()
    assert 'backlash' in page and 'kw_vs_kvsa.png' in page
    assert (tmp_path / 'report' / 'kw_vs_kvsa.png').stat().st_size > 1000


def test_bag_from_another_rig_is_refused(tmp_path):
    rig14 = load_rig(config_path('vsaut2_14bit.yaml'))
    bags = write_bags(draw(1, rig14, cause='none'), rig14, tmp_path, duration=3.0)
    proc = subprocess.run([sys.executable, '-m', 'vss_ros.apps.cli', 'analyze', *map(str, bags),
                           '--json', str(tmp_path / 'o.json')], capture_output=True, text=True,
                          env=dict(os.environ, PYTHONPATH=str(ROOT)), timeout=120)
    assert proc.returncode == 2 and 'rig.output_encoder_bits' in proc.stderr


def test_two_causes_at_once_are_reported_as_the_main_one_plus_the_other(tmp_path):
    import dataclasses

    from vss_ros.effects import Effects
    rig = load_rig()
    case = dataclasses.replace(draw(3001, rig, cause='backlash'),
                               effects=Effects(backlash_width=0.015, sensor_delay=0.03))
    bags = write_bags(case, rig, tmp_path, duration=40.0)
    j, _ = vss_analyze(bags, tmp_path / 'out.json')
    assert j['cause'] == 'backlash'
    assert j['parameters']['width'] == pytest.approx(0.015, rel=0.25)
    assert [o['cause'] for o in j['others']] == ['sensor_delay']
    assert j['others'][0]['parameters']['delay'] == pytest.approx(0.03, rel=0.25)


def test_recordings_of_different_walls_name_the_cause_of_either_group(tmp_path):
    # the report's two springs on one rig: the bags at Kvsa 200 and 400 against the 1000 N/m
    # wall, the one at 800 against the 200 N/m wall; the backlash is the rig's, shared
    import dataclasses

    from vss_ros_sim.plant import Wall
    rig = load_rig()
    stiff = draw(7000 + CAUSES.index('backlash'), rig, cause='backlash')
    soft = dataclasses.replace(stiff, wall=Wall(200.0, 2.0))
    bags = (write_bags(stiff, rig, tmp_path / 'stiff', duration=30.0)[:2]
            + write_bags(soft, rig, tmp_path / 'soft', duration=30.0)[2:])
    alone, _ = vss_analyze(bags[:2], tmp_path / 'alone.json')
    grouped, _ = vss_analyze(bags, tmp_path / 'grouped.json', '--wall-groups', 'k,k,s')
    per_bag, _ = vss_analyze(bags, tmp_path / 'per_bag.json', '--wall-groups', 'per-bag')
    for j in (alone, grouped, per_bag):
        assert j['cause'] == 'backlash'
        assert j['parameters']['width'] == pytest.approx(stiff.value, rel=0.15)
    kws = grouped['wall']['stiffness']
    assert kws[0] == kws[1] == pytest.approx(1000.0, rel=0.05)
    assert kws[2] == pytest.approx(200.0, rel=0.15)
    # one wall for all cannot fit; the analysis says so and what a wall per bag would give
    shared, out = vss_analyze(bags, tmp_path / 'shared.json')
    assert shared['cause'] == 'unexplained'
    assert any('--wall-groups' in n and 'backlash' in n for n in shared['notes'])
    # known walls, one per bag
    known, _ = vss_analyze(bags, tmp_path / 'known.json', '--wall-stiffness', '1000,1000,200')
    assert known['cause'] == 'backlash'
    assert known['gain']['kw_error_extended'] < 0.5 * known['gain']['kw_error_nominal']


def test_the_motor_encoders_quantisation_is_not_taken_for_a_belt_damping(tmp_path):
    """Clean 14-bit recordings: the measured q1, q2 drive the model's lightly damped output
    mode, which adds their quantisation to its residual (a few % of the floor); a belt
    damping lowers that share without explaining anything, and was named (LR 508). Scored
    net of each model's share, the answer is none."""
    from vss_ros.analysis.output_error import OutputErrorModel, prepare
    from vss_ros.bag import read_recording
    rig_file = config_path('vsaut2_14bit.yaml')
    rig = load_rig(rig_file)
    case = draw(5000, rig, cause='none')
    bags = write_bags(case, rig, tmp_path, duration=20.0)
    model = OutputErrorModel(rig, [prepare(read_recording(b, rig), rig) for b in bags])
    kw, dw = case.wall.stiffness, case.wall.damping
    share = model.input_noise({}, kw, dw) * 12.0
    assert 0.02 < share < 0.15
    assert model.input_noise({'belt_damping': 4.0}, kw, dw) * 12.0 < 0.7 * share
    # the right model's held-out error is the floor plus its share
    raw = model.mse({}, kw, dw, 'test') * 12.0
    assert raw - share == pytest.approx(1.0, abs=0.02) and raw > 1.02
    j, _ = vss_analyze(bags, tmp_path / 'out.json', rig=rig_file)
    assert j['cause'] == 'none', j['notes']
    assert any('quantisation of the motor encoders' in n for n in j['notes'])


def test_a_cause_that_only_mimics_an_uncatalogued_error_is_not_named(tmp_path):
    """An eccentric output encoder on one sine at 14 bit (outside the catalogue): a spring
    constant with a Hunt-Crossley wall brings the held-out error near the floor (1.19 x),
    but leaves a slow, repeatable error a right model does not; a right model (the clean
    case, its true wall) leaves none. The answer is unexplained, saying what is left."""
    from vss_ros.analysis.output_error import Fit, OutputErrorModel, prepare
    from vss_ros.bag import read_recording
    rig_file = config_path('vsaut2_14bit.yaml')
    rig = load_rig(rig_file)
    clean = draw(5000, rig, cause='none')
    (tmp_path / 'clean').mkdir()
    (tmp_path / 'ecc').mkdir()
    bags = write_bags(clean, rig, tmp_path / 'clean', duration=20.0)
    model = OutputErrorModel(rig, [prepare(read_recording(b, rig), rig) for b in bags])
    right = Fit(cause='none', value=None, kw=np.array([clean.wall.stiffness]),
                dw=np.array([clean.wall.damping]), mse_train=0.0, mse_test=0.0)
    slow, z = model.systematic(right)
    assert abs(slow) * 12.0 < 0.03 and z < 5.0, (slow * 12.0, z)
    case = draw(5007, rig, cause='out_of_catalogue')
    assert case.cause == 'out_of_catalogue'
    bags = write_bags(case, rig, tmp_path / 'ecc', duration=20.0)
    j, _ = vss_analyze(bags, tmp_path / 'out.json', rig=rig_file)
    assert j['cause'] == 'unexplained', (j['cause'], j['notes'])
    assert any('slow error' in n for n in j['notes']), j['notes']
