"""The effect catalogue (docs/model.md §1.7 names and parameter keys): what the plant can
simulate and the discrepancy analysis can name.

An ``Effects`` value switches any number of effects on; ``parse_effect('backlash:width=0.01')``
reads the command-line form. Three blocks exist beyond the catalogue: ``frame_damping``
(parasitic damping at the output, the report's "frame damping"),
``encoder_eccentricity`` (a harmonic error of the output encoder), and
``torque_disturbance`` (an unmodelled white torque at the output, what the estimator's
``torque_noise`` assumes): the analysis has no block for the latter two, so it must not
name them with a catalogue cause.

One name per cause: the setting that carries a cause (a field of ``Effects``, of the
estimator's configuration, a plant_sim parameter ``effects.<field>``) is ``field_name``:
the cause's name when its key is a word of it (``sensor_delay``), else ``<cause>_<key>``
(``backlash_width``); a cause's further setting is ``<cause>_<setting>``
(``spring_saturation_stop_stiffness``).
"""
from __future__ import annotations

from dataclasses import dataclass, fields
import math
from typing import NamedTuple

import numpy as np


class Cause(NamedTuple):
    key: str      # the parameter's key in ``name:key=value``
    unit: str


CATALOGUE = {
    'backlash': Cause('width', 'rad'),
    'coulomb_friction': Cause('torque', 'Nm'),
    'sensor_delay': Cause('delay', 's'),
    'belt_damping': Cause('damping', 'Nms/rad'),
    'spring_saturation': Cause('limit', 'rad'),
    'hunt_crossley': Cause('exponent', '-'),
}
# a wrong rig-file value is a cause too: ``rig.<key>`` (docs/model.md §1.6), its parameter
# ``value`` the key's true value; these are the values the output error depends on (the drive
# lag, the command delay and the encoder resolutions do not enter it: the analysis takes the
# measured motor positions)
RIG_CAUSES = {
    'rig.spring_stiffness': Cause('value', 'N/m'),
    'rig.pivot_travel': Cause('value', 'm'),
    'rig.belt_stiffness': Cause('value', 'Nm/rad'),
    'rig.lever_length': Cause('value', 'm'),
    'rig.output_inertia': Cause('value', 'kg m^2'),
    'rig.output_damping': Cause('value', 'Nms/rad'),
    'rig.wall_rest': Cause('value', 'm'),
}
EXTRA = {
    'frame_damping': Cause('damping', 'Nms/rad'),
    'encoder_eccentricity': Cause('amplitude', 'rad'),
    'torque_disturbance': Cause('torque', 'Nm/sqrt(Hz)'),
}
(E_BACKLASH, E_COULOMB, E_DELAY, E_RB, E_LIMIT, E_HC, E_FRAME, E_ECC, E_ECC_HARM,
 E_KSTOP, E_TDIST) = range(11)
N_EFFECTS = 11


class EffectError(ValueError):
    """An effect name or parameter the catalogue does not have."""


def is_rig_cause(name: str) -> bool:
    """A wrong rig-file value (``rig.<key>``), not an effect."""
    return name.startswith('rig.')


def cause_spec(name: str) -> Cause:
    """The catalogue's (a rig value's, or an extra block's) entry of cause ``name``."""
    spec = CATALOGUE.get(name) or RIG_CAUSES.get(name) or EXTRA.get(name)
    if spec is None:
        raise EffectError(f'unknown effect {name!r}; known: '
                          + ', '.join([*CATALOGUE, *RIG_CAUSES, *EXTRA]))
    return spec


def field_name(cause: str, setting: str | None = None) -> str:
    """The setting's name for ``cause`` (the module docstring's rule).

    ``setting`` None: the one that carries the cause, from its key; otherwise a further
    setting of the cause (``field_name('spring_saturation', 'stop_stiffness')``).
    """
    if setting is not None:
        return f'{cause}_{setting}'
    key = cause_spec(cause).key
    return cause if key in cause.split('_') else f'{cause}_{key}'


@dataclass(frozen=True)
class Effects:
    """Magnitudes of the simulated effects; the defaults switch every effect off."""

    backlash_width: float = 0.0       # total play [rad]
    coulomb_friction_torque: float = 0.0  # dry friction at the output [Nm]
    sensor_delay: float = 0.0         # output encoder lag [s]
    belt_damping: float = 0.0         # Rb parallel to the belt [Nms/rad]
    spring_saturation_limit: float = math.inf  # |phi| beyond which the spring bottoms out [rad]
    hunt_crossley_exponent: float = 1.0  # Hunt-Crossley exponent n (1: Kelvin-Voigt)
    frame_damping: float = 0.0        # extra output damping [Nms/rad]
    encoder_eccentricity_amplitude: float = 0.0  # output encoder harmonic error [rad]
    encoder_eccentricity_harmonic: float = 8.0   # its periods per revolution
    spring_saturation_stop_stiffness: float = 5000.0  # the bottomed-out spring's [Nm/rad]
    torque_disturbance: float = 0.0   # white torque at the output [Nm/sqrt(Hz)]

    def __post_init__(self) -> None:
        for f in fields(self):
            v = getattr(self, f.name)
            if not isinstance(v, (int, float)) or math.isnan(v) or v < 0.0:
                raise EffectError(f'effect parameter {f.name} must be a number >= 0, got {v!r}')
        if not 1.0 <= self.hunt_crossley_exponent <= 2.0:
            raise EffectError(f'hunt_crossley exponent must be within 1.0..2.0, got '
                              f'{self.hunt_crossley_exponent}')
        if self.spring_saturation_limit <= 0.0:
            raise EffectError('spring_saturation limit must be > 0 rad')

    def array(self) -> np.ndarray:
        """The magnitudes as the kernels take them (indices ``E_*``)."""
        return np.array([self.backlash_width, self.coulomb_friction_torque, self.sensor_delay,
                         self.belt_damping, self.spring_saturation_limit,
                         self.hunt_crossley_exponent, self.frame_damping,
                         self.encoder_eccentricity_amplitude,
                         self.encoder_eccentricity_harmonic,
                         self.spring_saturation_stop_stiffness, self.torque_disturbance])

    def active(self) -> dict[str, dict[str, float]]:
        """The switched-on effects as ``{name: {key: value}}`` (catalogue names and keys)."""
        out = {}
        default = Effects()
        for name, spec in {**CATALOGUE, **EXTRA}.items():
            fname = field_name(name)
            if getattr(self, fname) != getattr(default, fname):
                out[name] = {spec.key: float(getattr(self, fname))}
        return out

    def with_effect(self, name: str, value: float) -> Effects:
        """A copy with cause ``name``'s magnitude set to ``value``."""
        d = {f.name: getattr(self, f.name) for f in fields(self)}
        d[field_name(name)] = float(value)
        return Effects(**d)


def parse_effect(text: str, base: Effects | None = None) -> Effects:
    """Read ``name:key=value`` (e.g. ``backlash:width=0.012``) onto ``base``."""
    base = base or Effects()
    name, _, arg = text.partition(':')
    spec = CATALOGUE.get(name) or EXTRA.get(name)
    if spec is None:
        raise EffectError(f'unknown effect {name!r} in {text!r}; known: '
                          + ', '.join([*CATALOGUE, *EXTRA]))
    key, eq, value = arg.partition('=')
    if not eq or key != spec.key:
        raise EffectError(f'effect {name} takes {spec.key}=<{spec.unit}>, e.g. '
                          f'{name}:{spec.key}=0.01; got {text!r}')
    try:
        v = float(value)
    except ValueError:
        raise EffectError(f'{name}:{key} must be a number, got {value!r}') from None
    return base.with_effect(name, v)
