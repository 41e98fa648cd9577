"""The rig file: the bundled one loads, bad ones are refused with what to do."""
import pytest

from vss_ros.rig import config_path, load_rig, RigError


def test_bundled_rig_files_load_with_the_spec_values():
    rig = load_rig()
    assert rig.spring_stiffness == 30000.0 and rig.belt_stiffness == 894.9
    assert rig.r_resolution == pytest.approx(6.136e-3, rel=1e-3)
    assert 2 * rig.spring_stiffness * rig.pivot_travel ** 2 == pytest.approx(150.0)
    rig14 = load_rig(config_path('vsaut2_14bit.yaml'))
    assert rig14.output_encoder_bits == 14 and rig14.sample_rate == 400.0
    assert rig.mismatch(rig14) == ['rig.sample_rate: 200.0 vs 400.0',
                                   'rig.output_encoder_bits: 10.0 vs 14.0']


HEAD = '/**:\n  ros__parameters:\n    rig:\n'


def _write(tmp_path, body):
    p = tmp_path / 'rig.yaml'
    p.write_text(body)
    return p


@pytest.mark.parametrize('body,match', [
    (HEAD + '      lever_length: -0.2\n', 'lever_length must be > 0'),
    (HEAD + '      lever_lenght: 0.2\n', "unknown rig parameter 'rig.lever_lenght'"),
    (HEAD + '      sample_rate: fast\n', 'sample_rate must be a number'),
    ('/**:\n  ros__parameters:\n    other: 1\n', 'has no rig.* parameters'),
    ('rig:\n  lever_length: 0.2\n', 'has no ros__parameters section'),
    ('/**: [unclosed\n', 'not valid YAML'),
    (HEAD + '      output_encoder_bits: 10.5\n', 'must be an integer'),
])
def test_bad_rig_files_are_refused_with_the_reason(tmp_path, body, match):
    with pytest.raises(RigError, match=match):
        load_rig(_write(tmp_path, body))


def test_missing_rig_file_says_what_to_pass(tmp_path):
    with pytest.raises(RigError, match='pass --rig'):
        load_rig(tmp_path / 'nope.yaml')


def test_exponent_without_a_dot_reads_as_a_number(tmp_path):
    # PyYAML reads 1e-05 as a string; ROS reads a double: so do we
    rig = load_rig(_write(tmp_path, HEAD + '      q1_resolution: 1e-05\n'))
    assert rig.q1_resolution == 1e-5
