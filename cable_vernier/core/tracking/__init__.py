"""Cable-length tracking, one job per module (nothing is imported here: no import cost).

- ``params``: EstimatorParams, validated on construction, and its parameter table;
- ``kalman``: the length track, a Kalman filter on [length, radius, strain];
- ``mark_index``: the mark geometry (the lever (K - k1) dc + b) and the lookup tables;
- ``pulses``: colour readings -> mark pulses -> events (returned);
- ``layers``: the drum / layer model;
- ``health``: sensor health (dead / stuck);
- ``evidence``: the whole-mark shift evidence and the confirmation of an identification;
- ``identify``: the glue to the identification filter while the length is unknown;
- ``gating``: the event gate, the model choice and the rejection rules while tracking;
- ``readout``: what can be read of an estimator (length, sigma, status);
- ``feed``: a batch of inputs through the per-input calls (a driver loop);
- ``estimator``: LengthEstimator, the state machine composing them.
"""
