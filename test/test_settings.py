"""One declaration per estimator setting: the table, the kernel slots, the flags and the
documented parameter file all follow it."""
from dataclasses import fields
import math
from pathlib import Path

import numpy as np
import pytest

from vss_ros.estimator import EstimatorConfig
from vss_ros.estimator.config import kernel_config, TUNABLES
from vss_ros.estimator.layout import Cfg, Mem, N_CFG, N_MEM, N_STATES, State, STATE_NAMES
from vss_ros.rig import load_rig
from vss_ros.settings import (
    add_arguments,
    given_arguments,
    load_estimator_settings,
    parameter_file,
    PARAMETERS,
    to_configs,
)
from vss_ros.svf import SvfConfig

ROOT = Path(__file__).resolve().parent.parent


def test_layouts_name_every_slot_once():
    for enum, n in ((State, N_STATES), (Cfg, N_CFG), (Mem, N_MEM)):
        assert sorted(int(m) for m in enum) == list(range(n)), enum
    assert STATE_NAMES[State.KW] == 'kw' and STATE_NAMES[State.WALL_REST] == 'wall_rest'


def test_every_setting_is_a_parameter_and_every_parameter_a_setting():
    names = [p.name for p in PARAMETERS]
    assert len(names) == len(set(names))
    assert names == [f.name for f in fields(EstimatorConfig)] + ['wn', 'svf_damping']
    for p in PARAMETERS:
        assert p.text and p.unit, p.name
        assert p.check(p.default) is None, p.name


def test_kernel_config_fills_every_slot_from_the_declarations():
    rig = load_rig()
    cfg = EstimatorConfig(alpha_k=3.0, kw0_std=1234.0, change_rate=0.02, belt_anticipation=False)
    c = kernel_config(rig, cfg)
    assert c.shape == (N_CFG,)
    slots = [t.slot for t in TUNABLES if t.slot is not None]
    assert len(slots) == len(set(slots))
    assert c[Cfg.ALPHA_K] == 3.0 and c[Cfg.KW0_STD] == 1234.0 and c[Cfg.CHANGE_RATE] == 0.02
    assert c[Cfg.BELT] == 0.0 and c[Cfg.TS] == rig.ts
    # off is 0 in the settings, infinity in the kernels
    assert math.isinf(c[Cfg.R_DOT_NOISE]) and math.isinf(c[Cfg.SPRING_LIMIT])
    c = kernel_config(rig, cfg.replace(spring_saturation_limit=0.01))
    assert c[Cfg.SPRING_LIMIT] == 0.01


def test_the_documented_parameter_file_is_the_one_the_declarations_write():
    assert (ROOT / 'config' / 'estimator.yaml').read_text() == parameter_file(), \
        'run: python -m vss_ros.settings --write config/estimator.yaml'
    cfg, svf = load_estimator_settings(ROOT / 'config' / 'estimator.yaml')
    assert cfg == EstimatorConfig() and svf == SvfConfig()


def test_flags_are_derived_and_override_only_when_given():
    import argparse
    ap = argparse.ArgumentParser()
    add_arguments(ap.add_argument_group('estimator'))
    args = ap.parse_args(['--alpha-k', '2.5', '--no-belt-anticipation', '--n-substeps', '4',
                          '--svf-damping', '0.7'])
    given = given_arguments(args)
    assert given == {'alpha_k': 2.5, 'belt_anticipation': False, 'n_substeps': 4,
                     'svf_damping': 0.7}
    cfg, svf = to_configs(given)
    assert cfg.alpha_k == 2.5 and not cfg.belt_anticipation and svf.a == 0.7
    assert given_arguments(ap.parse_args([])) == {}


@pytest.mark.parametrize('text,match', [
    ('play_width: 0.01', "now called 'backlash_width'"),
    ('alpha_kk: 1.0', "did you mean 'alpha_k'"),
    ('alpha_k: -1.0', r'alpha_k = -1.0 is outside'),
    ('wn: .nan', 'wn must be a number'),
])
def test_a_bad_parameter_file_says_what_is_wrong(tmp_path, text, match):
    f = tmp_path / 'p.yaml'
    f.write_text(f'/vsa/estimator:\n  ros__parameters:\n    {text}\n')
    with pytest.raises(ValueError, match=match):
        load_estimator_settings(f)


def test_other_nodes_sections_are_skipped(tmp_path):
    f = tmp_path / 'p.yaml'
    f.write_text('/vsa/bridge:\n  ros__parameters:\n    port: /dev/ttyACM0\n'
                 '/vsa/estimator:\n  ros__parameters:\n    kw_noise: 2.0\n    rig_file: x\n')
    cfg, _ = load_estimator_settings(f)
    assert cfg.kw_noise == 2.0
    assert np.isfinite(cfg.kw0_std)


def test_the_readme_table_is_the_declarations():
    text = (ROOT / 'README.md').read_text()
    begin, end = '<!-- parameters:begin -->\n', '<!-- parameters:end -->'
    table = text[text.index(begin) + len(begin):text.index(end)]
    from vss_ros.settings import parameter_table
    assert table == parameter_table(), "the README's parameter table is stale: paste " \
        'python -c "from vss_ros.settings import parameter_table; print(parameter_table())"'
