"""The cable-length estimator, public names: the code is in ``cable_vernier.core.tracking``.

- ``tracking.estimator``: LengthEstimator, the state machine;
- ``tracking.params``: EstimatorParams (validated) and its parameter table;
- ``tracking.outputs``: LengthSample, VernierEvent, EstimatorState, FeedResult;
- ``tracking.kalman``, ``mark_index``, ``pulses``, ``layers``, ``health``, ``evidence``: the
  length track, mark geometry, colour pulses, drum layers, sensor health, and the
  whole-mark evidence with the confirmation.
"""
from cable_vernier.core.tracking.estimator import LengthEstimator
from cable_vernier.core.tracking.outputs import (EstimatorState, FeedResult, LengthSample,
                                                 VernierEvent)
from cable_vernier.core.tracking.params import EstimatorParams, parameter_table

__all__ = ['EstimatorParams', 'EstimatorState', 'FeedResult', 'LengthEstimator',
           'LengthSample', 'parameter_table', 'VernierEvent']
