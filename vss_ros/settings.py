"""Estimator and SVF settings as ROS 2 parameters: one table for the node and the tools.

``PARAMETERS`` is derived from the config dataclasses' declarations (``vss_ros.tunable``):
the estimator node declares exactly these (with descriptors and ranges), ``vss replay``
takes each as a flag, and the offline tools read the same names from a parameter file, so
a tuning found live replays offline unchanged. ``python -m vss_ros.settings --write
config/estimator.yaml`` writes the documented parameter file from the same table.
"""
from __future__ import annotations

import argparse
from dataclasses import fields
import difflib
from pathlib import Path

import yaml

from vss_ros.estimator import EstimatorConfig
from vss_ros.estimator.config import TUNABLES
from vss_ros.svf import SvfConfig
from vss_ros.tunable import field_of, Tunable, tunables_of

SVF_PARAMETERS = tunables_of(SvfConfig)
PARAMETERS: tuple[Tunable, ...] = TUNABLES + SVF_PARAMETERS
BY_NAME = {p.name: p for p in PARAMETERS}
# names an earlier parameter file may hold, and what they are called now
RENAMED = {'play_width': 'backlash_width', 'friction_torque': 'coulomb_friction_torque',
           'spring_limit': 'spring_saturation_limit',
           'stop_stiffness': 'spring_saturation_stop_stiffness',
           'wall_exponent': 'hunt_crossley_exponent'}


def defaults() -> dict:
    """Every parameter's default value, by name."""
    return {p.name: p.default for p in PARAMETERS}


def check(name: str, value) -> str | None:
    """Why ``value`` is not acceptable for parameter ``name`` (None if it is)."""
    p = BY_NAME.get(name)
    if p is None:
        return unknown(name)
    return p.check(value)


def unknown(name: str) -> str:
    """The error for a parameter name the estimator does not have."""
    if name in RENAMED:
        return f'parameter {name!r} is now called {RENAMED[name]!r}: rename it in the file'
    close = difflib.get_close_matches(name, BY_NAME, n=1)
    hint = f'; did you mean {close[0]!r}?' if close else ''
    return f'unknown parameter {name!r}{hint} (the list: vss replay --help)'


def to_configs(values: dict) -> tuple[EstimatorConfig, SvfConfig]:
    """Build the configs from parameter values (missing names take defaults)."""
    d = defaults()
    d.update(values)
    for name, value in d.items():
        reason = check(name, value)
        if reason:
            raise ValueError(reason)
    est = {f.name: d[f.name] for f in fields(EstimatorConfig)}
    est['n_substeps'] = int(est['n_substeps'])
    svf = {field_of(SvfConfig, p.name): float(d[p.name]) for p in SVF_PARAMETERS}
    return EstimatorConfig(**est), SvfConfig(**svf)


def load_estimator_settings(path: str | Path) -> tuple[EstimatorConfig, SvfConfig]:
    """The configs of a ROS 2 parameter file (``load_values``)."""
    return to_configs(load_values(path))


def load_values(path: str | Path) -> dict:
    """The estimator's parameters in a ROS 2 parameter file, by name: the sections of nodes
    named ``estimator`` or ``svf`` (any namespace) must hold only their parameters (an
    unknown name is an error that says what it may be), other nodes' sections are
    skipped."""
    doc = yaml.safe_load(Path(path).read_text()) or {}
    values = {}
    for node, section in doc.items():
        if not (isinstance(section, dict) and 'ros__parameters' in section):
            continue
        params = section['ros__parameters'] or {}
        ours = str(node).rstrip('/').split('/')[-1] in ('estimator', 'svf', '**')
        for k, v in params.items():
            if k in BY_NAME:
                values[k] = v
            elif ours and not k.startswith('rig.') and k not in NODE_ONLY:
                raise ValueError(f'{path}: {node}: {unknown(k)}')
    return values


# the estimator node's own parameters (not estimator settings) and those rclpy declares on
# every node, allowed in its section (test_nodes checks them against the node)
NODE_ONLY = ('rig_file', 'svf_source', 'svf_node', 'stale_timeout', 'svf_wait_samples',
             'command_wait_samples', 'use_sim_time', 'start_type_description_service')


def add_arguments(group: argparse._ArgumentGroup, exclude: tuple[str, ...] = ()) -> None:
    """A flag for each parameter (``--alpha-k``, ``--belt-anticipation`` /
    ``--no-belt-anticipation``), default None: not given."""
    for p in PARAMETERS:
        if p.name in exclude:
            continue
        flag = '--' + p.name.replace('_', '-')
        if p.is_bool:
            group.add_argument(flag, action=argparse.BooleanOptionalAction, default=None,
                               help=f'{p.description} (default {p.default})')
        else:
            group.add_argument(flag, type=int if p.integer else float, default=None,
                               metavar=p.unit if p.unit != '-' else 'X',
                               help=f'{p.describe()}; default {p.default:g}')


def given_arguments(args: argparse.Namespace) -> dict:
    """The parameters given as flags, by name."""
    return {p.name: getattr(args, p.name) for p in PARAMETERS
            if getattr(args, p.name, None) is not None}


def parameter_file(node: str = '/vsa/estimator', svf_node: str = '/vsa/svf') -> str:
    """The documented parameter file: every parameter at its default, with unit, range and
    text."""
    out = ['# Estimator and SVF tuning (ROS 2 parameter file), every setting at its default.',
           '# Written by `python -m vss_ros.settings --write config/estimator.yaml` from the',
           '# declarations in vss_ros/estimator/config.py and vss_ros/svf.py. The estimator and',
           '# svf nodes read it at launch; `vss replay --estimator-params FILE` reads the same',
           '# names offline.']
    for name, params in ((node, TUNABLES), (svf_node, SVF_PARAMETERS)):
        out += [f'{name}:', '  ros__parameters:']
        for p in params:
            value = ('true' if p.default else 'false') if p.is_bool else repr(p.default)
            out.append(f'    {p.name}: {value}  # {p.describe()}')
    return '\n'.join(out) + '\n'


def parameter_table() -> str:
    """The parameters as a Markdown table (the README's, checked against this by a test)."""
    rows = ['| parameter | default | unit | range | what it does |', '|---|---|---|---|---|']
    for p in PARAMETERS:
        rng = 'true / false' if p.is_bool else f'{p.low:g} .. {p.high:g}'
        default = str(p.default).lower() if p.is_bool else f'{p.default:g}'
        rows.append(f'| `{p.name}` | {default} | {p.unit} | {rng} | {p.description} |')
    return '\n'.join(rows) + '\n'


def main() -> None:
    ap = argparse.ArgumentParser(description='print or write the documented parameter file')
    ap.add_argument('--write', type=Path, help='write it here instead of printing it')
    args = ap.parse_args()
    text = parameter_file()
    if args.write:
        args.write.write_text(text)
    else:
        print(text, end='')


if __name__ == '__main__':
    main()
