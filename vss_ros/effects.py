"""The effect catalogue of the plant simulation (SPEC 4.1 names and parameter keys).

An ``Effects`` value switches any number of effects on; ``parse_effect('backlash:width=0.01')``
reads the command-line form. Three blocks exist beyond the catalogue: ``frame_damping``
(parasitic damping at the output, the report's "frame damping"),
``encoder_eccentricity`` (a harmonic error of the output encoder), and
``torque_disturbance`` (an unmodelled white torque at the output, what the estimator's
``torque_noise`` assumes): the analysis has no block for the latter two, so it must not
name them with a catalogue cause.
"""
from __future__ import annotations

from dataclasses import dataclass, fields
import math

import numpy as np

# cause name -> (field, parameter key, unit)
CATALOGUE = {
    'backlash': ('backlash_width', 'width', 'rad'),
    'coulomb_friction': ('coulomb_torque', 'torque', 'Nm'),
    'sensor_delay': ('sensor_delay', 'delay', 's'),
    'belt_damping': ('belt_damping', 'damping', 'Nms/rad'),
    'spring_saturation': ('spring_limit', 'limit', 'rad'),
    'hunt_crossley': ('hc_exponent', 'exponent', '-'),
}
EXTRA = {
    'frame_damping': ('frame_damping', 'damping', 'Nms/rad'),
    'encoder_eccentricity': ('eccentricity', 'amplitude', 'rad'),
    'torque_disturbance': ('torque_disturbance', 'torque', 'Nm/sqrt(Hz)'),
}
(E_BACKLASH, E_COULOMB, E_DELAY, E_RB, E_LIMIT, E_HC, E_FRAME, E_ECC, E_ECC_HARM,
 E_KSTOP, E_TDIST) = range(11)
N_EFFECTS = 11


class EffectError(ValueError):
    """An effect name or parameter the catalogue does not have."""


@dataclass(frozen=True)
class Effects:
    """Magnitudes of the simulated effects; the defaults switch every effect off."""

    backlash_width: float = 0.0       # total play [rad]
    coulomb_torque: float = 0.0       # dry friction at the output [Nm]
    sensor_delay: float = 0.0         # output encoder lag [s]
    belt_damping: float = 0.0         # Rb parallel to the belt [Nms/rad]
    spring_limit: float = math.inf    # |phi| beyond which the spring bottoms out [rad]
    hc_exponent: float = 1.0          # Hunt-Crossley exponent n (1: Kelvin-Voigt)
    frame_damping: float = 0.0        # extra output damping [Nms/rad]
    eccentricity: float = 0.0         # output encoder harmonic error amplitude [rad]
    eccentricity_harmonic: float = 8.0  # periods per revolution
    stop_stiffness: float = 5000.0    # stiffness of the bottomed-out spring [Nm/rad]
    torque_disturbance: float = 0.0   # white torque at the output [Nm/sqrt(Hz)]

    def __post_init__(self) -> None:
        for f in fields(self):
            v = getattr(self, f.name)
            if not isinstance(v, (int, float)) or math.isnan(v) or v < 0.0:
                raise EffectError(f'effect parameter {f.name} must be a number >= 0, got {v!r}')
        if not 1.0 <= self.hc_exponent <= 2.0:
            raise EffectError(f'hunt_crossley exponent must be within 1.0..2.0, got '
                              f'{self.hc_exponent}')
        if self.spring_limit <= 0.0:
            raise EffectError('spring_saturation limit must be > 0 rad')

    def array(self) -> np.ndarray:
        return np.array([self.backlash_width, self.coulomb_torque, self.sensor_delay,
                         self.belt_damping, self.spring_limit, self.hc_exponent,
                         self.frame_damping, self.eccentricity, self.eccentricity_harmonic,
                         self.stop_stiffness, self.torque_disturbance])

    def active(self) -> dict[str, dict[str, float]]:
        """The switched-on effects as ``{name: {key: value}}`` (catalogue names and keys)."""
        out = {}
        default = Effects()
        for name, (fname, key, _unit) in {**CATALOGUE, **EXTRA}.items():
            if getattr(self, fname) != getattr(default, fname):
                out[name] = {key: float(getattr(self, fname))}
        return out

    def with_effect(self, name: str, value: float) -> Effects:
        spec = CATALOGUE.get(name) or EXTRA.get(name)
        if spec is None:
            raise EffectError(f'unknown effect {name!r}; known: '
                              + ', '.join([*CATALOGUE, *EXTRA]))
        d = {f.name: getattr(self, f.name) for f in fields(self)}
        d[spec[0]] = float(value)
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
    if not eq or key != spec[1]:
        raise EffectError(f'effect {name} takes {spec[1]}=<{spec[2]}>, e.g. '
                          f'{name}:{spec[1]}=0.01; got {text!r}')
    try:
        v = float(value)
    except ValueError:
        raise EffectError(f'{name}:{key} must be a number, got {value!r}') from None
    return base.with_effect(name, v)
