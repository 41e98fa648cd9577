"""The rig file: one ROS 2 parameter file (keys ``rig.*``) read by every node and tool.

docs/model.md §1.6 is the contract. Units are SI throughout; angles in rad.
"""
from __future__ import annotations

from dataclasses import asdict, dataclass, fields
import json
import math
import os
from pathlib import Path
import sys

import numpy as np
import yaml


def config_path(name: str) -> Path:
    """A bundled file of ``config/``: the source tree's, else the installed share/ one.

    Installed means the package's share directory on ``AMENT_PREFIX_PATH`` (a colcon
    install, as ``ros2 run`` finds it), else under ``sys.prefix`` (pip).
    """
    src = Path(__file__).resolve().parent.parent / 'config' / name
    if src.exists():
        return src
    for prefix in filter(None, os.environ.get('AMENT_PREFIX_PATH', '').split(os.pathsep)):
        candidate = Path(prefix) / 'share' / 'vss_ros' / 'config' / name
        if candidate.exists():
            return candidate
    return Path(sys.prefix) / 'share' / 'vss_ros' / 'config' / name


DEFAULT_RIG = config_path('vsaut2.yaml')


class RigError(ValueError):
    """A rig file that is missing, malformed or physically impossible."""


@dataclass(frozen=True)
class Rig:
    """Identified parameters of one vsaUT-II-like rig.

    Attributes (SI)
    ---------------
    spring_stiffness : k [N/m] of each internal spring.
    pivot_travel : l [m], the length over which the pivot moves.
    output_inertia : J [kg m^2] at the output.
    output_damping : Dvsa [Nms/rad] at the output.
    belt_stiffness : Kb [Nm/rad], belt stiffness seen at the output.
    lever_length : L [m] from the output axis to the wall attachment.
    wall_rest : xw0 [m], contact when ``r L > xw0``.
    wall_rest_std : [m] how well ``wall_rest`` is known (1 sigma; 0: exactly).
    sample_rate : [Hz] of sensors, commands and estimator.
    output_encoder_bits : resolution of the absolute output encoder.
    q1_resolution : [m] motor-1 encoder step at the joint.
    q2_resolution : [rad] motor-2 encoder step at the joint.
    command_delay : [s] from a command being sent to it acting in the drives.
    drive_time_constant : [s] first-order lag of the velocity-controlled drives.
    q1_min, q1_max : [m] pivot travel limits.
    """

    name: str = 'vsaut2'
    spring_stiffness: float = 30000.0
    pivot_travel: float = 0.05
    output_inertia: float = 0.0108
    output_damping: float = 0.012
    belt_stiffness: float = 894.9
    lever_length: float = 0.2
    wall_rest: float = 0.01
    wall_rest_std: float = 0.005
    sample_rate: float = 200.0
    output_encoder_bits: int = 10
    q1_resolution: float = 1.0e-5
    q2_resolution: float = 4.76e-5
    command_delay: float = 0.005
    drive_time_constant: float = 0.004
    q1_min: float = 0.0145
    q1_max: float = 0.047

    def __post_init__(self) -> None:
        for f in fields(self):
            value = getattr(self, f.name)
            if f.name == 'name':
                continue
            if not isinstance(value, (int, float)) or not math.isfinite(value):
                raise RigError(f'rig.{f.name} must be a finite number, got {value!r}')
            if f.name in ('command_delay', 'wall_rest_std') and value < 0.0:
                raise RigError(f'rig.{f.name} must be >= 0, got {value}')
            if (f.name not in ('command_delay', 'drive_time_constant', 'wall_rest_std')
                    and value <= 0.0):
                raise RigError(f'rig.{f.name} must be > 0, got {value}')
        if not 1 <= self.output_encoder_bits <= 24:
            raise RigError('rig.output_encoder_bits must be 1..24, got '
                           f'{self.output_encoder_bits}')
        if not 0.0 < self.q1_min < self.q1_max < self.pivot_travel:
            raise RigError('rig.q1_min < rig.q1_max < rig.pivot_travel must hold, got '
                           f'{self.q1_min}, {self.q1_max}, {self.pivot_travel}')

    @property
    def ts(self) -> float:
        """Sample time [s]."""
        return 1.0 / self.sample_rate

    @property
    def r_resolution(self) -> float:
        """Output encoder step [rad]."""
        return 2.0 * math.pi / 2 ** self.output_encoder_bits

    def to_dict(self) -> dict:
        return asdict(self)

    def to_json(self) -> str:
        return json.dumps(self.to_dict(), sort_keys=True)

    def replace(self, **changes) -> Rig:
        d = self.to_dict()
        d.update(changes)
        return Rig(**d)

    def physics_array(self) -> np.ndarray:
        """Parameters packed for the compiled kernels (order: see ``model.P_*``)."""
        return np.array([self.spring_stiffness, self.pivot_travel, self.output_inertia,
                         self.output_damping, self.belt_stiffness, self.lever_length,
                         self.wall_rest], dtype=np.float64)

    def mismatch(self, other: Rig, rtol: float = 1e-9) -> list[str]:
        """Names and values of the physical keys in which two rigs differ.

        ``wall_rest_std`` is knowledge of the rig, not the rig: not compared.
        """
        out = []
        for f in fields(self):
            if f.name in ('name', 'wall_rest_std'):
                continue
            a, b = float(getattr(self, f.name)), float(getattr(other, f.name))
            if not math.isclose(a, b, rel_tol=rtol, abs_tol=0.0):
                out.append(f'rig.{f.name}: {a!r} vs {b!r}')
        return out


def _flatten(d: dict, prefix: str = '') -> dict:
    out = {}
    for key, value in d.items():
        name = f'{prefix}{key}'
        if isinstance(value, dict):
            out.update(_flatten(value, name + '.'))
        else:
            out[name] = value
    return out


def rig_from_parameters(params: dict) -> Rig:
    """Build a Rig from flat ``{'rig.key': value}`` parameters (unknown keys rejected)."""
    known = {f.name: f.type for f in fields(Rig)}
    kwargs = {}
    for key, value in params.items():
        if not key.startswith('rig.'):
            continue
        name = key[4:]
        if name not in known:
            raise RigError(f'unknown rig parameter {key!r}; known: '
                           + ', '.join(f'rig.{k}' for k in known))
        if name == 'name':
            kwargs[name] = str(value)
        elif name == 'output_encoder_bits':
            if isinstance(value, bool) or not float(value).is_integer():
                raise RigError(f'rig.output_encoder_bits must be an integer, got {value!r}')
            kwargs[name] = int(value)
        else:
            if isinstance(value, str):
                # PyYAML (YAML 1.1) reads 1e-05 without a dot as a string; ROS reads a double
                try:
                    value = float(value)
                except ValueError:
                    pass
            if isinstance(value, bool) or not isinstance(value, (int, float)):
                raise RigError(f'{key} must be a number, got {value!r}')
            kwargs[name] = float(value)
    return Rig(**kwargs)


def load_rig(path: str | Path | None = None) -> Rig:
    """Read a rig file (a ROS 2 parameter file with ``rig.*`` keys).

    The first section with ``ros__parameters`` is used (``/**`` or a node name).
    """
    path = Path(path) if path is not None else DEFAULT_RIG
    try:
        doc = yaml.safe_load(path.read_text())
    except FileNotFoundError:
        raise RigError(f'rig file {path} does not exist; pass --rig with the path to your '
                       'rig file (the bundled one is config/vsaut2.yaml)') from None
    except yaml.YAMLError as exc:
        raise RigError(f'rig file {path} is not valid YAML: {exc}') from None
    if not isinstance(doc, dict):
        raise RigError(f'rig file {path} must be a ROS 2 parameter file '
                       '(/**: ros__parameters: rig: ...)')
    for section in doc.values():
        if isinstance(section, dict) and 'ros__parameters' in section:
            params = _flatten(section['ros__parameters'] or {})
            if not any(k.startswith('rig.') for k in params):
                raise RigError(f'rig file {path} has no rig.* parameters')
            return rig_from_parameters(params)
    raise RigError(f'rig file {path} has no ros__parameters section; expected '
                   '/**: ros__parameters: rig: ...')


def write_rig(rig: Rig, path: str | Path) -> Path:
    """Write ``rig`` as a rig file (a ROS 2 parameter file that ``load_rig`` reads back)."""
    lines = ['/**:', '  ros__parameters:', '    rig:']
    for key, value in rig.to_dict().items():
        lines.append(f'      {key}: {value}' if isinstance(value, str) else
                     f'      {key}: {value!r}')
    path = Path(path)
    path.write_text('\n'.join(lines) + '\n')
    return path


def rig_from_json(text: str) -> Rig:
    return Rig(**json.loads(text))
