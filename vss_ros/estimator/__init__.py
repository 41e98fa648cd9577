"""The estimator: an extended Kalman filter with the update law, in compiled kernels.

``Estimator`` steps it sample by sample (the live node) or over a whole recording
(``Estimator.run``, the offline replay): the same kernels in both.
"""
from vss_ros.estimator.config import ConfigError, EstimatorConfig
from vss_ros.estimator.layout import N_STATES, State, STATE_NAMES, Z95
from vss_ros.estimator.streaming import Estimator

__all__ = ['ConfigError', 'Estimator', 'EstimatorConfig', 'N_STATES', 'State', 'STATE_NAMES',
           'Z95']
