"""Miscalibrated-rig cases for testing ``vss analyze``: the rig differs from its rig file in one
value (and optionally carries an effect), the recordings are what a user of the rig file gets.

``draw(seed, rig, key)`` picks the factor (5 to 30 % off, either way, within the key's
physical range), a random motion and the wall; ``write_bags`` simulates the true rig with the
pivot placed where the rig file puts it for each Kvsa (the user sets Kvsa from the file) and
writes bags that carry the rig file (what the user's recorder stores), no truth. ``truth``:
the true value of the key. ``reference_bags`` does the same with ``reference_plant`` (a
simulation the analysis shares no code with).
"""
from __future__ import annotations

from dataclasses import dataclass
import math
from pathlib import Path

import numpy as np

from vss_ros.bag import write_recording
from vss_ros.controller import q1_reference
from vss_ros.effects import Effects
from vss_ros.model import zero_deflection_stiffness
from vss_ros.profiles import Profile
from vss_ros.rig import Rig
from vss_ros_sim.plant import simulate, Wall

# the rig-file values the output error depends on (rig.<key>)
KEYS = ('spring_stiffness', 'pivot_travel', 'belt_stiffness', 'lever_length', 'output_inertia',
        'output_damping')
KVSA = (200.0, 400.0, 800.0)


@dataclass(frozen=True)
class RigCase:
    key: str
    factor: float          # true value / rig file's value
    file_rig: Rig          # what the rig file says
    true_rig: Rig          # what the rig is
    wall: Wall
    profile: Profile
    effects: Effects = Effects()
    kvsa: tuple = KVSA

    @property
    def truth(self) -> float:
        return float(getattr(self.true_rig, self.key))

    def describe(self) -> str:
        eff = ', '.join(f'{n} {p}' for n, p in self.effects.active().items())
        return (f'rig.{self.key} x{self.factor:.3f} ({self.truth:.4g})'
                + (f' + {eff}' if eff else '') + f', wall {self.wall.stiffness:g} N/m')


def draw(seed: int, rig: Rig, key: str, factor: float | None = None,
         kw: float = 1000.0, effects: Effects | None = None) -> RigCase:
    """A case whose true ``rig.<key>`` is ``factor`` (drawn: 5-30 % off) times the file's."""
    if key not in KEYS:
        raise ValueError(f'unknown rig key {key!r}; known: {", ".join(KEYS)}')
    rng = np.random.default_rng([seed, KEYS.index(key)])
    if factor is None:
        size = float(rng.uniform(0.05, 0.30))
        up = bool(rng.integers(2))
        if key == 'pivot_travel':
            up = True          # the pivot's travel limits sit just inside the file's value
        if key == 'output_damping':
            size *= 10.0       # the output's damping barely shows: several times off
        factor = 1.0 + size if up else 1.0 / (1.0 + size)
    true = rig.replace(**{key: getattr(rig, key) * factor})
    profile = Profile(kind='random', frequency=float(rng.uniform(0.5, 1.0)),
                      seed=int(rng.integers(1 << 30)))
    return RigCase(key=key, factor=float(factor), file_rig=rig, true_rig=true,
                   wall=Wall(kw, 2.0), profile=profile, effects=effects or Effects())


def write_bags(case: RigCase, directory: Path, duration: float = 60.0) -> list[Path]:
    """Recordings of the true rig at the file's Kvsa settings, stored with the rig file."""
    paths = []
    t = case.true_rig
    for kv in case.kvsa:
        q1 = q1_reference(case.file_rig, kv)
        kv_true = float(zero_deflection_stiffness(q1, t.spring_stiffness, t.pivot_travel))
        rec = simulate(t, duration, kvsa_reference=kv_true, wall=case.wall,
                       profile=case.profile, effects=case.effects)
        paths.append(write_recording(Path(directory) / f'kvsa{kv:g}', case.file_rig, rec,
                                     with_truth=False))
    return paths


def reference_bags(case: RigCase, directory: Path, duration: float = 20.0,
                   frequencies=(0.45, 0.8, 1.3)) -> list[Path]:
    """The same with ``reference_plant``: its motion (open-loop multisine), the true rig."""
    from vss_ros_sim.reference_plant import (
        ReferenceWall,
        simulate_reference,
        write_reference_bag,
    )
    rig = {k: float(v) for k, v in case.true_rig.to_dict().items() if k != 'name'}
    paths = []
    for kv in case.kvsa:
        q1 = q1_reference(case.file_rig, kv)
        k0 = float(zero_deflection_stiffness(q1, rig['spring_stiffness'], rig['pivot_travel']))
        rec = simulate_reference(rig, duration, [ReferenceWall(case.wall.stiffness,
                                                               case.wall.damping,
                                                               rig['wall_rest'])],
                                 kvsa=k0, frequencies=tuple(frequencies))
        path = Path(directory) / f'ref_kvsa{kv:g}'
        write_reference_bag(path, rec)
        paths.append(path)
    return paths


def relative_error(got: float, case: RigCase) -> float:
    return abs(got - case.truth) / case.truth if math.isfinite(got) else math.inf
