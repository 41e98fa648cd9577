"""Hidden-effect cases for testing ``vss analyze``: a cause and magnitude drawn at random.

``draw(seed, rig)`` picks the cause (one of the catalogue, ``none``, or an effect outside the
catalogue), its magnitude (one to a few encoder steps of effect on the output), the motion
profile and the wall; ``write_bags`` simulates the recordings at several Kvsa and writes
bags holding only what a rig recording holds (no truth, no scenario metadata).
"""
from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from vss_ros.bag import write_recording
from vss_ros.effects import CATALOGUE, Effects
from vss_ros.profiles import Profile
from vss_ros.rig import Rig
from vss_ros_sim.plant import simulate, Wall

CAUSES = ('none', *CATALOGUE, 'out_of_catalogue')
KVSA = (200.0, 400.0, 800.0)
TYPICAL_DELTA = 0.0175  # [m] wall penetration of the default motion at Kvsa 400


@dataclass(frozen=True)
class Case:
    cause: str
    key: str | None
    value: float | None
    effects: Effects
    wall: Wall
    profile: Profile
    kvsa: tuple = KVSA

    def describe(self) -> str:
        mag = f' {self.key}={self.value:.4g}' if self.key else ''
        return (f'{self.cause}{mag}, wall {self.wall.stiffness:.4g} N/m, '
                f'{self.profile.kind} {self.profile.frequency:g} Hz')


def draw(seed: int, rig: Rig, cause: str | None = None) -> Case:
    rng = np.random.default_rng(seed)
    cause = cause or str(rng.choice(CAUSES))
    steps = rng.uniform(1.5, 4.0)       # effect size in encoder steps
    scale = rig.r_resolution / (2 * np.pi / 1024)   # 1 at 10 bit, 1/16 at 14 bit
    kw = float(rng.choice([200.0, 1000.0]))
    kind = str(rng.choice(['sine', 'multisine', 'random']))
    freq = float(rng.uniform(0.4, 1.0))
    profile = Profile(kind=kind, frequency=freq, seed=int(rng.integers(1 << 30)))
    key, value, eff = None, None, Effects()
    if cause == 'backlash':
        key, value = 'width', steps * rig.r_resolution
    elif cause == 'coulomb_friction':
        key, value = 'torque', float(rng.uniform(0.6, 2.0) * scale)
    elif cause == 'sensor_delay':
        key, value = 'delay', float(rng.uniform(0.015, 0.05) * scale ** 0.5)
    elif cause == 'belt_damping':
        # the belt's effect on r scales with the wall torque: the stiff wall, faster motion
        key, value = 'damping', float(rng.uniform(100.0, 300.0) * scale)
        profile = Profile(kind='multisine', frequency=max(freq, 0.8), seed=profile.seed)
        kw = 1000.0
    elif cause == 'spring_saturation':
        key, value = 'limit', float(rng.uniform(0.008, 0.013))
        kw = 1000.0   # saturation needs the larger deflections of the stiffer wall
    elif cause == 'hunt_crossley':
        key, value = 'exponent', float(rng.uniform(1.3, 1.8))
        kw = 1000.0   # against the soft wall the output barely feels the wall's shape
    if key is not None:
        eff = Effects().with_effect(cause, value)
    if cause == 'hunt_crossley':
        kw = kw * TYPICAL_DELTA ** (1.0 - value)   # the same force at typical penetration
    if cause == 'out_of_catalogue':
        eff = Effects().with_effect('encoder_eccentricity', steps * rig.r_resolution / 2)
    return Case(cause=cause, key=key, value=value, effects=eff, wall=Wall(kw, 2.0),
                profile=profile)


def write_bags(case: Case, rig: Rig, directory: Path, duration: float = 40.0) -> list[Path]:
    paths = []
    for kv in case.kvsa:
        rec = simulate(rig, duration, kvsa_reference=kv, wall=case.wall, profile=case.profile,
                       effects=case.effects)
        paths.append(write_recording(Path(directory) / f'kvsa{kv:g}', rig, rec,
                                     with_truth=False))
    return paths
