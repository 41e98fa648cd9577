"""One name per cause: the effect catalogue's rule names the simulator's and the estimator's
setting of each cause alike, and the command-line form reads as before."""
from dataclasses import fields

import pytest

from vss_ros.effects import CATALOGUE, EffectError, Effects, EXTRA, field_name, parse_effect
from vss_ros.estimator import EstimatorConfig

FIELDS = {'backlash': 'backlash_width', 'coulomb_friction': 'coulomb_friction_torque',
          'sensor_delay': 'sensor_delay', 'belt_damping': 'belt_damping',
          'spring_saturation': 'spring_saturation_limit',
          'hunt_crossley': 'hunt_crossley_exponent', 'frame_damping': 'frame_damping',
          'encoder_eccentricity': 'encoder_eccentricity_amplitude',
          'torque_disturbance': 'torque_disturbance'}


def test_the_rule_gives_each_cause_its_field():
    assert {c: field_name(c) for c in {**CATALOGUE, **EXTRA}} == FIELDS
    assert field_name('spring_saturation', 'stop_stiffness') == 'spring_saturation_stop_stiffness'
    with pytest.raises(EffectError, match='unknown effect'):
        field_name('backlash_width')


def test_every_setting_of_the_plant_is_a_cause_field_or_a_causes_further_setting():
    further = {'encoder_eccentricity_harmonic', 'spring_saturation_stop_stiffness'}
    assert {f.name for f in fields(Effects)} == set(FIELDS.values()) | further
    assert further == {field_name('encoder_eccentricity', 'harmonic'),
                       field_name('spring_saturation', 'stop_stiffness')}


def test_the_estimator_has_the_same_field_for_every_catalogue_cause():
    names = {f.name for f in fields(EstimatorConfig)}
    assert {field_name(c) for c in CATALOGUE} | {'spring_saturation_stop_stiffness'} <= names


@pytest.mark.parametrize('cause', [*CATALOGUE, *EXTRA])
def test_the_command_line_form_sets_the_causes_field(cause):
    text = f'{cause}:{(CATALOGUE.get(cause) or EXTRA[cause]).key}=1.25'
    e = parse_effect(text)
    assert getattr(e, field_name(cause)) == 1.25
    assert e.active() == {cause: {(CATALOGUE.get(cause) or EXTRA[cause]).key: 1.25}}
