"""Automatic initialization of the cable length from sensor events (paper sections 3, 5.3).

At power-up only drum increments are known. A filter is fed, in time order, the odometry
``travel`` (signed change of the cable length since the filter started, m: negative while
coiling) and sensor events (sensor 1..kmax, colour id, travel at the event). It reports the
hypotheses still alive and, once one is certain, the identified length.

One module per job:

- ``tables``: the event table of eq. (4) laid out for the filters (``tables_for``);
- ``base``: the interface ``InitFilter`` and ``Hypothesis``;
- ``window`` (section 3): n successive colours seen by one sensor identify the mark;
- ``elimination`` (section 5.3 as written): each event must have the sensor and colour
  the hypothesis predicts, or the hypothesis is removed;
- ``robust_model`` and ``robust``: a likelihood over the initial length on a grid, with
  misread, missed and spurious detections and a relative odometry error, any motion; it
  declares only when the best hypothesis reaches 1 - alpha, and ends ``failed`` when no
  hypothesis explains the data under its error model;
- ``factory``: the filters by name (``make_filter``);
- ``stream``: a small event-stream simulator (``simulate_events``);
- ``evaluation``: the trial loop of ``cable-vernier init-cost`` and ``sequence_search``
  (``run_trial``, ``evaluate``, ``summarize``).

Every public name is importable from this package.
"""
from cable_vernier.core.initialization.base import Hypothesis, InitFilter
from cable_vernier.core.initialization.elimination import EliminationFilter
from cable_vernier.core.initialization.evaluation import (evaluate, run_trial, summarize,
                                                          Summary, trial_rng, TrialResult,
                                                          wrong_tolerance)
from cable_vernier.core.initialization.factory import make_filter, METHODS
from cable_vernier.core.initialization.robust import Observation, RobustFilter
from cable_vernier.core.initialization.robust_model import (poisson_tail, RATE_FLOOR,
                                                            RobustParams)
from cable_vernier.core.initialization.stream import (SimEvent, simulate_events, Stream,
                                                      StreamNoise)
from cable_vernier.core.initialization.tables import (check_travel, direction_of, InitTables,
                                                      tables_for)
from cable_vernier.core.initialization.window import WindowFilter

__all__ = [
    'check_travel', 'direction_of', 'EliminationFilter', 'evaluate', 'Hypothesis',
    'InitFilter', 'InitTables', 'make_filter', 'METHODS', 'Observation', 'poisson_tail',
    'RATE_FLOOR', 'RobustFilter', 'RobustParams', 'run_trial', 'SimEvent', 'simulate_events',
    'Stream', 'StreamNoise', 'summarize', 'Summary', 'tables_for', 'trial_rng', 'TrialResult',
    'WindowFilter', 'wrong_tolerance',
]
