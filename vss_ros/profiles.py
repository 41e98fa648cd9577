"""Motion profiles for the q2 reference (sine, multisine, random smooth).

Each profile starts at ``start`` [rad] at rest, ramps smoothly to ``center`` over ``ramp``
seconds (bringing the output into contact with the wall), and adds the excitation, faded
in over the same ramp. ``evaluate(t)`` works on floats and arrays.
"""
from __future__ import annotations

from dataclasses import dataclass, field
import math

import numpy as np

KINDS = ('sine', 'multisine', 'random', 'hold')


class ProfileError(ValueError):
    """A motion profile that cannot be built."""


def _smoothstep(s):
    s = np.clip(s, 0.0, 1.0)
    return s * s * (3.0 - 2.0 * s), 6.0 * s * (1.0 - s)


@dataclass(frozen=True)
class Profile:
    """q2 reference [rad] as a function of time [s].

    kind : 'sine', 'multisine', 'random' (smooth random: random phases and amplitudes of
        sines between 0.5 and 2 times ``frequency``) or 'hold'.
    center, amplitude [rad]; frequency [Hz]; ramp [s]; seed for 'random'.
    """

    kind: str = 'sine'
    center: float = 0.15
    amplitude: float = 0.05
    frequency: float = 0.5
    ramp: float = 1.0
    start: float = 0.0
    seed: int = 0
    _comp: tuple = field(default=(), repr=False, compare=False)

    def __post_init__(self) -> None:
        if self.kind not in KINDS:
            raise ProfileError(f'profile kind must be one of {KINDS}, got {self.kind!r}')
        for name in ('center', 'amplitude', 'frequency', 'ramp', 'start'):
            v = getattr(self, name)
            if not isinstance(v, (int, float)) or not math.isfinite(v):
                raise ProfileError(f'profile {name} must be a finite number, got {v!r}')
        if self.amplitude < 0.0 or self.frequency <= 0.0 or self.ramp <= 0.0:
            raise ProfileError('profile amplitude must be >= 0, frequency and ramp > 0')
        if self.kind == 'sine':
            comp = ((1.0, self.frequency, 0.0),)
        elif self.kind == 'multisine':
            f = self.frequency
            comp = ((0.6, f, 0.0), (0.3, 2.3 * f, 1.0), (0.2, 4.1 * f, 2.0))
        elif self.kind == 'random':
            rng = np.random.default_rng(self.seed)
            freqs = self.frequency * rng.uniform(0.5, 2.0, 6)
            amps = rng.uniform(0.3, 1.0, 6) / freqs
            amps = amps / amps.sum()
            phases = rng.uniform(0.0, 2.0 * math.pi, 6)
            comp = tuple(zip(amps.tolist(), freqs.tolist(), phases.tolist()))
        else:
            comp = ()
        object.__setattr__(self, '_comp', comp)

    def evaluate(self, t):
        """(q2_ref [rad], q2_ref_dot [rad/s]) at time(s) ``t`` [s]."""
        t = np.asarray(t, dtype=np.float64)
        w, wd = _smoothstep(t / self.ramp)
        wd = wd / self.ramp
        e = np.zeros_like(t)
        ed = np.zeros_like(t)
        for a, f, p in self._comp:
            om = 2.0 * math.pi * f
            e = e + a * np.sin(om * t + p) - a * math.sin(p)
            ed = ed + a * om * np.cos(om * t + p)
        e, ed = self.amplitude * e, self.amplitude * ed
        q = self.start + (self.center - self.start) * w + w * e
        qd = (self.center - self.start) * wd + wd * e + w * ed
        return q, qd
