"""Recordings the estimator was not built with: ``vss_ros_sim.reference_plant`` (docs/model.md §1
integrated by scipy, no code shared with the project's plant, ideal drives, the bag written
with rosbags directly, wall-clock stamps, no rig metadata), replayed with ``vss replay`` as a
user would."""
import json
from pathlib import Path

from conftest import vss
import numpy as np

from vss_ros.pipeline import Z95
from vss_ros_sim.reference_plant import (
    read_rig_yaml,
    ReferenceWall,
    simulate_reference,
    write_reference_bag,
)

RIG14 = Path(__file__).resolve().parent.parent / 'config/vsaut2_14bit.yaml'


RIG10 = RIG14.parent / 'vsaut2.yaml'
MULTI = (0.17, 0.31, 0.53, 0.89, 1.37)     # [Hz] a slow multi-sine from rest
MULTI2 = (0.13, 0.29, 0.47, 0.71, 1.19)    # [Hz] ... and another


def _replay(bag: Path, *args: str, rig_file: Path = RIG14) -> tuple[str, dict]:
    out = bag.with_suffix('.json')
    stdout = vss('replay', bag, '--rig', rig_file, '--json', out, *args).stdout
    return stdout, json.loads(out.read_text())


def _recording(tmp_path: Path, walls: list[ReferenceWall], rig_file: Path = RIG14,
               t_end: float = 30.0, frequencies: tuple[float, ...] = (0.5,)) -> Path:
    rig = read_rig_yaml(rig_file)
    rec = simulate_reference(rig, t_end, walls, frequencies=frequencies)
    bag = tmp_path / 'reference'
    write_reference_bag(bag, rec)
    return bag


def test_the_report_s_sine_on_an_independent_plant_gives_its_wall(tmp_path):
    """The report's 14-bit / 400 Hz case on the 0.5 Hz sine: Kw within 0.5 %, Dw 2 within 5 %,
    both intervals holding the truth (measured: Kw -0.04 %, Dw 2.00 [0.0, 4.0] over 60 s: the
    noise-free sine's readings repeat every period, and the interval counts them once)."""
    rest = read_rig_yaml(RIG14)['wall_rest']
    stdout, est = _replay(_recording(tmp_path, [ReferenceWall(1000.0, 2.0, rest)]))
    assert abs(est['kw']['value'] - 1000.0) < 5.0, stdout
    assert est['kw']['low95'] <= 1000.0 <= est['kw']['high95'], stdout
    assert abs(est['dw']['value'] - 2.0) < 0.1, stdout
    assert est['dw']['low95'] <= 2.0 <= est['dw']['high95'], stdout
    assert 'first contact at 0.' in stdout     # since the start, not the wall-clock stamp


def test_a_recording_that_repeats_itself_bit_for_bit_is_not_taken_for_new_information(tmp_path):
    """The report's sine at 14 bit / 400 Hz is 800 samples a period on a noise-free plant:
    from its second period on the readings repeat the first bit for bit, the same
    quantisation errors again. Each period taken as new information, the wall 1 mm beyond a
    10 mm prior read Dw 2.76 [2.29, 3.23] N s/m for 2 at 30 s (2.72 [2.35, 3.10] at 60 s;
    the wall 1 mm nearer: Kw 1003.0 +- 1.3 N/m, 2.3 sd off). The filter still passes over
    the copies (its estimate is as it was); the interval it gives out counts them once
    (``estimator.repeats``). At 0.5037 Hz nothing repeats in whole samples:
    the readings dither and the interval is the filter's own, narrow and holding the truth."""
    rest = read_rig_yaml(RIG14)['wall_rest'] + 0.001
    est = {}
    for f in (0.5, 0.5037):
        (tmp_path / str(f)).mkdir()
        bag = _recording(tmp_path / str(f), [ReferenceWall(1000.0, 2.0, rest)],
                         frequencies=(f,))
        stdout, est[f] = _replay(bag, '--wall-rest-std', '0.01')
        for name, truth in (('kw', 1000.0), ('dw', 2.0)):
            assert est[f][name]['low95'] <= truth <= est[f][name]['high95'], (f, stdout)
    width = {f: e['dw']['high95'] - e['dw']['low95'] for f, e in est.items()}
    assert width[0.5] > 3.0 * width[0.5037], width
    assert abs(est[0.5]['dw']['value'] - 2.0) < 1.0 and abs(est[0.5037]['dw']['value'] - 2.0) < 0.3


def test_a_wall_touched_again_and_again_is_learnt_once(tmp_path):
    """The sine leaves the wall for a second every cycle. With its place unknown (a 10 mm
    prior, the wall 1 mm off it) each return was taken for a new wall and learnt afresh: 30
    restarts in 60 s, Kw -2.2 % at the end (-8.5 % at 10 bit). A known wall is kept over the
    time away; a different one would show in the change detector."""
    rest = read_rig_yaml(RIG14)['wall_rest'] + 0.001
    stdout, est = _replay(_recording(tmp_path, [ReferenceWall(1000.0, 2.0, rest)]),
                          '--wall-rest-std', '0.01')
    assert stdout.count('wall learnt afresh at') == 1, stdout
    line = next(ln for ln in stdout.splitlines() if 'wall learnt afresh at' in ln)
    assert ',' not in line.split(' s (')[0], stdout       # once: at the first contact
    assert abs(est['kw']['value'] - 1000.0) < 10.0, stdout
    assert est['kw']['low95'] <= 1000.0 <= est['kw']['high95'], stdout
    assert abs(est['wall_rest']['value'] - rest) < 2e-4, stdout


def test_a_recording_that_starts_at_rest_by_the_wall_finds_it(tmp_path):
    """10 bit, the place unknown (a 10 mm prior, the wall 5 mm nearer), a slow multi-sine
    from rest that is in contact 0.2 s in. A lever at rest reads a frozen quantisation
    error (-0.63 Nm of wall torque here); learnt as the free motion's noise it set the
    contact threshold at 3.8 Nm, above the wall's 2 Nm: no contact in 60 s. The frozen
    error's bound is now added to the threshold, not learnt as noise (measured over three
    such motions: Kw -0.8 to -1.5 % at 60 s, covered)."""
    rest = read_rig_yaml(RIG10)['wall_rest'] - 0.005
    bag = _recording(tmp_path, [ReferenceWall(1000.0, 2.0, rest)], RIG10, frequencies=MULTI)
    stdout, est = _replay(bag, '--wall-rest-std', '0.01', rig_file=RIG10)
    assert 'first contact at 0.' in stdout, stdout
    assert abs(est['kw']['value'] - 1000.0) < 40.0, stdout
    assert est['kw']['low95'] <= 1000.0 <= est['kw']['high95'], stdout
    assert abs(est['wall_rest']['value'] - rest) < 1e-3, stdout


def test_a_softer_wall_met_only_a_few_mm_deep_at_10_bit_is_found(tmp_path):
    """1000 -> 200 N/m at 30 s under the slow multi-sine (contacts mostly 1-5 mm deep, less
    than a few steps of r at 10 bit): the two walls' torques differ by 1-2 RMS of the
    change test's residual, which the run test never called; Kw drifted to 538 +- 36 at
    60 s for 200, no restart. The residual averaged over a second is now a test of its own,
    and a wall learnt afresh that is weak is not taken as gone while the lever has not
    been deep enough to tell. Until a test is sure, the interval says what the averaged
    residual says: before, Kw 994 +- 53 N/m until the change was called 3.7 s after the
    step (the interval held 200 on 31 % of the in-contact samples from 30.5 to 35 s, all
    after the call); now 463 +- 190 at 31.5 s (measured: 83 %, Kw +8.5 % at 60 s)."""
    rest = read_rig_yaml(RIG10)['wall_rest']
    walls = [ReferenceWall(1000.0, 2.0, rest), ReferenceWall(200.0, 2.0, rest, 30.0)]
    bag = _recording(tmp_path, walls, RIG10, 60.0, MULTI)
    csv = tmp_path / 'estimates.csv'
    stdout, est = _replay(bag, '--csv', csv, rig_file=RIG10)
    assert abs(est['kw']['value'] - 200.0) < 30.0, stdout
    assert est['kw']['low95'] <= 200.0 <= est['kw']['high95'], stdout
    rows = np.genfromtxt(csv, delimiter=',', names=True)
    after = (rows['t_rel'] >= 30.5) & (rows['t_rel'] < 35.0) & (rows['contact'] > 0.5)
    held = np.abs(rows['kw'][after] - 200.0) <= Z95 * np.sqrt(rows['var_kw'][after])
    assert after.sum() > 100 and held.mean() > 0.7, (after.sum(), held.mean())


def test_a_shallow_wall_learnt_slowly_is_learnt_again_about_its_estimate(tmp_path):
    """10 bit, the place unknown (a 10 mm prior, the wall 5 mm beyond it), the second slow
    multi-sine: contacts 1-4 mm deep, the first one's window without a kink (the place
    starts at the prior), Kw known to a third only 5 s later. Linearised about the contact's
    fit all the way, the filter ended at 664 +- 118 N/m for 1000, its interval beside the
    truth for most of the minute; that contact is now run again about the estimate once Kw
    is known (``estimator.rerun.relinearise``)."""
    rest = read_rig_yaml(RIG10)['wall_rest'] + 0.005
    bag = _recording(tmp_path, [ReferenceWall(1000.0, 2.0, rest)], RIG10, 60.0, MULTI2)
    stdout, est = _replay(bag, '--wall-rest-std', '0.01', rig_file=RIG10)
    assert est['kw']['low95'] <= 1000.0 <= est['kw']['high95'], stdout
    assert est['kw']['high95'] - est['kw']['low95'] < 1000.0, stdout
    assert abs(est['wall_rest']['value'] - rest) < 1e-3, stdout


def test_a_slow_shallow_wall_sampled_at_1_khz_is_as_honest_as_at_200_hz(tmp_path):
    """10 bit at 1 kHz, the place unknown (the wall 1 mm beyond a 10 mm prior), the second
    slow multi-sine. A slow lever's quantisation error persists; its inflation was capped at
    200 samples, 1 s at 200 Hz but 0.2 s at 1 kHz, so the faster rig read errors that last
    as fresh ones: Kw's interval held the truth on 30 % of the in-contact samples from 10 s
    (at 200 Hz: 100 %). The cap is a time (``estimator.config.QUANT_CAP_RATE``)."""
    rig_file = tmp_path / 'vsaut2_1khz.yaml'
    rig_file.write_text(RIG10.read_text().replace('sample_rate: 200.0', 'sample_rate: 1000.0'))
    assert read_rig_yaml(rig_file)['sample_rate'] == 1000.0
    rest = read_rig_yaml(rig_file)['wall_rest'] + 0.001
    bag = _recording(tmp_path, [ReferenceWall(1000.0, 2.0, rest)], rig_file, 60.0, MULTI2)
    csv = tmp_path / 'estimates.csv'
    stdout, est = _replay(bag, '--wall-rest-std', '0.01', '--csv', csv, rig_file=rig_file)
    rows = np.genfromtxt(csv, delimiter=',', names=True)
    late = (rows['t_rel'] >= 10.0) & (rows['contact'] > 0.5)
    held = np.abs(rows['kw'][late] - 1000.0) <= Z95 * np.sqrt(rows['var_kw'][late])
    assert late.sum() > 1000 and held.mean() > 0.9, (late.sum(), held.mean(), stdout)
