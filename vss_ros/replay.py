"""Offline replay: run the estimator over a recorded bag, write estimates, summarise."""
from __future__ import annotations

from dataclasses import dataclass
import math
from pathlib import Path

import numpy as np

from vss_ros.bag import BagData, BagWriter, joint_state, TOPIC_ESTIMATE, TOPIC_SVF
from vss_ros.estimator import EstimatorConfig, STATE_NAMES
from vss_ros.pipeline import estimate, EstimateResult
from vss_ros.rig import Rig
from vss_ros.svf import flatten, SVF_NAMES, SvfConfig


@dataclass(frozen=True)
class Interval:
    """An estimate with its 95 % interval, and whether the data identify it."""

    name: str
    value: float
    low: float
    high: float
    unit: str

    @property
    def identifiable(self) -> bool:
        """The interval excludes zero and is narrower than the estimate itself."""
        half = 0.5 * (self.high - self.low)
        return self.low > 0.0 and half < 0.5 * abs(self.value)

    def line(self, truth: float | None = None) -> str:
        s = (f'{self.name} = {self.value:.4g} {self.unit}  '
             f'(95 % interval {self.low:.4g} .. {self.high:.4g})')
        if truth is not None and math.isfinite(truth) and truth != 0.0:
            s += f'  truth {truth:.4g}, error {100.0 * (self.value - truth) / truth:+.2f} %'
        if not self.identifiable:
            s += ('  NOT IDENTIFIABLE at this resolution and excitation: the interval '
                  'contains 0 or is wider than the estimate')
        return s


def summarise(result: EstimateResult) -> dict[str, Interval]:
    out = {}
    for name, unit in (('kw', 'N/m'), ('dw', 'N s/m'), ('kvsa', 'Nm/rad'), ('wall_rest', 'm')):
        v, lo, hi = result.final(name)
        out[name] = Interval(name, v, lo, hi, unit)
    return out


def replay(data: BagData, rig: Rig, config: EstimatorConfig | None = None,
           svf: SvfConfig | None = None) -> EstimateResult:
    """Run SVF + EKF + update law over a recording read by ``bag.read_recording``."""
    return estimate(rig, data.t, data.y, data.u_t, data.u, config, svf)


def write_estimates_bag(path: str | Path, rig: Rig, result: EstimateResult,
                        progress=None) -> Path:
    """Estimates (``/vsa/estimate``: position = value, effort = variance) and ``/vsa/svf``."""
    with BagWriter(path, rig, {'source': 'vss replay'}) as w:
        for k in range(result.t.shape[0]):
            if np.isnan(result.x[k, 0]):
                continue
            tk = float(result.t[k])
            w.write(TOPIC_ESTIMATE, tk, joint_state(tk, STATE_NAMES, result.x[k],
                                                    effort=result.var[k]))
            w.write(TOPIC_SVF, tk, joint_state(tk, SVF_NAMES,
                                               flatten(result.svf[k])))
            if progress is not None:
                progress(1)
    return Path(path)


def write_estimates_csv(path: str | Path, result: EstimateResult) -> Path:
    """One row per sample: ``t`` [s] (the stamp, to the nanosecond: wall-clock stamps of a
    bridge recording need 19 digits), ``t_rel`` [s] since the first sample, the posterior
    means, their variances and the contact flag."""
    header = (['t', 't_rel'] + list(STATE_NAMES) + [f'var_{n}' for n in STATE_NAMES]
              + ['contact'])
    t = np.asarray(result.t, dtype=np.float64)
    values = np.column_stack([result.x, result.var, result.contact.astype(float)])
    with open(path, 'w') as f:
        f.write(','.join(header) + '\n')
        for tk, row in zip(t, values):
            f.write(f'{tk:.9f},{tk - t[0]:.9f},' + ','.join(f'{v:.10g}' for v in row) + '\n')
    return Path(path)
