"""vss analyze names a wrong rig-file value (``rig.<key>``), alone or beside an effect, says
when the recordings cannot tell two causes apart and what to record, and never stops on a
candidate whose fit fails.

The recordings come from rigs that differ from their rig file in one value
(``vss_ros_sim.miscalibrated``: the pivot set from the file for each Kvsa, bags carrying the
file, no truth); the test runs ``vss analyze`` as a user would and checks the JSON against
the hidden truth.
"""
import json
import math
import os
from pathlib import Path
import subprocess
import sys

import numpy as np
import pytest

from vss_ros.analysis import analyze as A
from vss_ros.analysis import output_error as OE
from vss_ros.analysis.jobs import local_cluster
from vss_ros.bag import read_recording
from vss_ros.effects import is_rig_cause
from vss_ros.rig import load_rig
from vss_ros_sim import hidden, miscalibrated

ROOT = Path(__file__).resolve().parent.parent


def vss_analyze(bags, out, *extra):
    args = [sys.executable, '-m', 'vss_ros.apps.cli', 'analyze', *map(str, bags), '--json',
            str(out), *map(str, extra)]
    proc = subprocess.run(args, capture_output=True, text=True, timeout=900,
                          env=dict(os.environ, PYTHONPATH=str(ROOT)))
    assert proc.returncode == 0, proc.stdout + proc.stderr
    return json.loads(Path(out).read_text()), proc.stdout


def short_model(tmp_path, groups, kw=None, dw=None, duration=6.0):
    rig = load_rig()
    case = hidden.draw(3, rig, cause='out_of_catalogue')   # an eccentric output encoder
    paths = hidden.write_bags(case, rig, tmp_path, duration)
    exps = [OE.prepare(read_recording(p, rig), rig) for p in paths]
    model = OE.OutputErrorModel(rig, exps, kw, dw, groups)
    return rig, exps, model


def test_a_one_parameter_candidate_on_the_sparse_path_is_fitted(tmp_path):
    """Known walls, a wall group per bag: the candidate's value (and the places) only; scipy's
    sparse path fails below three parameters (IndexError in solve_trust_region_2d)."""
    rig, exps, model = short_model(tmp_path, ['a', 'b', 'c'], kw=1000.0, dw=2.0)
    model.fit_place = False     # the candidate's value alone
    specs = OE.param_specs(rig, exps)
    kw, dw = np.full(3, 1000.0), np.full(3, 2.0)
    fit = model.fit('backlash', specs, kw, dw)
    assert fit.failed == '' and math.isfinite(fit.mse_test) and fit.value is not None


def test_a_failing_candidate_is_reported_failed_and_the_others_still_fit(tmp_path):
    """A rig value whose range reaches a massless output (J = 0: the simulation is not
    finite) fails with its reason; the other candidates are fitted as before."""
    rig, exps, model = short_model(tmp_path, None)
    specs = OE.param_specs(rig, exps)
    specs['rig.output_inertia'] = OE.ParamSpec('value', 0.0, 1.0, (0.0,))
    nominal = model.fit('none', specs, np.array([1000.0]), np.array([2.0]))
    fits = A._fit_all(model, specs, nominal, workers=1)
    failed = {f.cause: f.failed for f in fits if f.failed}
    assert list(failed) == ['rig.output_inertia'] and failed['rig.output_inertia']
    assert all(math.isfinite(f.mse_test) for f in fits if not f.failed)
    assert len(fits) == len(OE.CANDIDATES)


def test_an_uncatalogued_discrepancy_with_known_walls_per_bag_is_answered(tmp_path):
    """An eccentric output encoder, the walls known, one group per bag: an answer, no
    traceback, and no catalogued effect or rig value named."""
    rig = load_rig()
    case = hidden.draw(3, rig, cause='out_of_catalogue')
    bags = hidden.write_bags(case, rig, tmp_path, 20.0)
    j, _ = vss_analyze(bags, tmp_path / 'o.json', '--wall-stiffness',
                       f'{case.wall.stiffness:g}', '--wall-damping', '2',
                       '--wall-groups', 'per-bag')
    assert j['cause'] in ('unexplained', 'none'), j['cause']
    assert not any(c.get('failed') for c in j['candidates'])


def check_rig_case(case, j):
    """The right key named (or among the indistinguishable, with the experiment that
    decides: never an effect alone), its value within 5 %, no further effect named."""
    want = f'rig.{case.key}'
    assert j['cause'] == want or want in j['indistinguishable'], (case.describe(), j['cause'],
                                                                 j['indistinguishable'])
    assert all(is_rig_cause(o['cause']) for o in j['others']), j['others']
    if j['indistinguishable']:
        assert j['confidence'] < 1.0 and j['next_experiment'].startswith('cannot tell')
    if j['cause'] == want:
        assert j['parameters']['value'] == pytest.approx(case.truth, rel=0.05)
        low, high = j['parameter_intervals'][want]['value']
        assert low < j['parameters']['value'] < high


@pytest.mark.accuracy
@pytest.mark.slow
@pytest.mark.parametrize('key', ['belt_stiffness', 'spring_stiffness', 'lever_length'])
def test_a_wrong_rig_value_is_named_with_its_value(tmp_path, key):
    rig = load_rig()
    case = miscalibrated.draw(11, rig, key, factor={'belt_stiffness': 0.75,
                                                    'spring_stiffness': 0.9,
                                                    'lever_length': 1.05}[key])
    bags = miscalibrated.write_bags(case, tmp_path, 30.0)
    j, out = vss_analyze(bags, tmp_path / 'o.json', '--wall-stiffness', '1000',
                         '--write-rig', tmp_path / 'fixed.yaml')
    check_rig_case(case, j)
    assert j['gain']['kw_error_extended'] < 0.01 < j['gain']['kw_error_nominal']
    # the corrected rig file differs from the file in the named key alone
    fixed = load_rig(tmp_path / 'fixed.yaml')
    assert [m.split(':')[0] for m in fixed.mismatch(rig)] == [j['cause']]
    assert f'the rig file says {getattr(rig, key):.4g}' in out


@pytest.mark.accuracy
@pytest.mark.slow
def test_the_rig_file_right_names_nothing(tmp_path):
    rig = load_rig()
    case = miscalibrated.draw(12, rig, 'belt_stiffness', factor=1.0)
    j, _ = vss_analyze(miscalibrated.write_bags(case, tmp_path, 30.0), tmp_path / 'o.json',
                       '--wall-stiffness', '1000')
    assert j['cause'] == 'none' and j['indistinguishable'] == [] and j['others'] == []


@pytest.mark.accuracy
@pytest.mark.slow
def test_one_kvsa_cannot_tell_the_spring_constant_from_the_pivot_travel(tmp_path):
    """At one pivot position both values scale the spring's stiffness alike: their fits
    explain the data equally (held-out likelihoods within IND_LR), so neither is named alone
    with confidence. On 30 s at Kvsa 400 with the rig file's wall place the 15 % error is
    significant, and the lever, the belt, a play and the wall's place explain it as well:
    whichever is named, both values are among the indistinguishable, with the wider Kvsa
    range that decides (or the answer is none)."""
    rig = load_rig()
    case = miscalibrated.draw(14, rig, 'spring_stiffness', factor=0.85)
    case = miscalibrated.RigCase(**{**case.__dict__, 'kvsa': (400.0,)})
    j, _ = vss_analyze(miscalibrated.write_bags(case, tmp_path, 30.0), tmp_path / 'o.json',
                       '--wall-stiffness', '1000')
    lr = {c['cause']: c['lr_statistic'] for c in j['candidates']}
    assert abs(lr['rig.spring_stiffness'] - lr['rig.pivot_travel']) < A.IND_LR
    if j['cause'] != 'none':
        assert set(j['indistinguishable']) >= {'rig.spring_stiffness', 'rig.pivot_travel'}
        assert j['confidence'] < 0.9 and 'wider Kvsa range' in j['next_experiment']
    else:
        assert j['cause'] == 'none' and j['others'] == []


@pytest.mark.accuracy
@pytest.mark.slow
def test_a_wrong_belt_in_the_reference_plant_is_named(tmp_path):
    """The same on recordings of ``reference_plant`` (a simulation the analysis shares no
    code with)."""
    rig = load_rig()
    case = miscalibrated.draw(15, rig, 'belt_stiffness', factor=0.75)
    bags = miscalibrated.reference_bags(case, tmp_path, 12.0)
    j, _ = vss_analyze(bags, tmp_path / 'o.json', '--wall-stiffness', '1000',
                       '--ignore-rig-mismatch')
    check_rig_case(case, j)


@pytest.mark.slow
def test_the_fits_on_a_dask_cluster_give_the_same_answer(tmp_path):
    """A local Dask cluster of two worker processes, bound to 127.0.0.1: the same cause,
    parameters and candidates as the fits in this process."""
    rig = load_rig()
    case = hidden.draw(7001, rig, cause='backlash')
    datas = [read_recording(p, rig) for p in hidden.write_bags(case, rig, tmp_path, 6.0)]
    here = A.analyze(datas, rig, workers=1).to_json()
    cluster = local_cluster(2)
    try:
        assert cluster.scheduler_address.startswith('tcp://127.0.0.1:')
        there = A.analyze(datas, rig, scheduler=cluster.scheduler_address).to_json()
    finally:
        cluster.close()
    for key in ('cause', 'parameters', 'candidates', 'others', 'wall'):
        assert there[key] == here[key], key
