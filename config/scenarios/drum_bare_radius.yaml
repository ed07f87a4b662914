# The bare drum radius read as the first layer's axis (issue 13): the integrator measured the
# drum surface, 0.1 m, and configured it as drum.first_layer_radius; the first layer's axis is
# half a cable diameter (2 mm) above. With the drum content given, the predicted layer changes
# are then 0.6 m and 1.2 m off until the radius measured on the current layer corrects them.
# Same trajectory as drum_recross.yaml.
name: drum_bare_radius
description: >-
  paper29 winch, plain drum whose first layer axis is 2 mm above the configured one, holding
  80 m at length 0, 2 mm jitter, 2 % misreads and misses, 1 % spurious
  pulses; identifies at 40 m on layer 1, then crosses the changes near 48.0 m and 14.7 m
  six times each, both ways.
config: paper29
seed: 14
rate: 1000
initial_length: 40.0
drum:
  # The drum SURFACE, m: the first axis is at 0.102 m, d/2 above the 0.1 m configured as axis.
  bare_radius: 0.1
  layer_pitch: 0.004
  turns_per_layer: 50.0
  crossover: 0.25
  coiled_at_zero: 80.0
  path_length: 16.0
sensors: {rgb_noise: 6.0, jitter: 0.002, latency: 0.002, misread: 0.02, miss: 0.02,
          spurious: 0.01}
trajectory:
  - {length: 37.0, speed: 0.3}       # identification
  - {length: 56.0, speed: 0.7}       # change 0, first crossing (layer 1 -> 0)
  - {length: 42.0, speed: 0.7}       # back (0 -> 1)
  - {length: 56.0, speed: 0.8}
  - {length: 47.6, speed: 0.5}       # 0.3 m past the change, then back before an event
  - {length: 52.0, speed: 0.5}
  - {length: 42.0, speed: 0.9}
  - {length: 55.0, speed: 0.6}
  - {wait: 1.0}
  - {length: 10.0, speed: 0.9}       # change 1, first crossing (1 -> 2)
  - {length: 22.0, speed: 0.7}
  - {length: 9.0, speed: 0.8}
  - {length: 14.9, speed: 0.5}
  - {length: 14.3, speed: 0.5}
  - {length: 24.0, speed: 0.9}
  - {length: 8.0, speed: 0.6}
  - {length: 30.0, speed: 0.9}
# The drum content is given (the bench also runs it with coiled_at_zero null: learned).
estimator:
  coiled_at_zero: 80.1
  path_length: 16.0
  colour_latency: 0.002
  misread: 0.02
  miss: 0.02
  spurious: 0.01
  event_sigma: 0.002
