# Layer changes crossed back and forth (issue 13): the paper29 winch on a plain drum holding
# 80 m at length 0, so that its first two layer changes (about 48.6 m and 15.9 m) lie in the
# working range; each is crossed six times, in both directions, once reversing 0.3 m past
# it (before the next event). Keys as in paper29_60m.yaml.
name: drum_recross
description: >-
  paper29 winch, plain drum (layer pitch = cable diameter, 50 turns per layer) holding 80 m at
  length 0, 2 mm jitter, 2 % misreads and misses, 1 % spurious
  pulses; identifies at 40 m on layer 1, then crosses the changes near 48.6 m and 15.9 m
  six times each, both ways.
config: paper29
seed: 13
rate: 1000
initial_length: 40.0
drum:
  # The axis of the first layer, m (the drum surface is 2 mm below it).
  base_radius: 0.1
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
  - {length: 48.3, speed: 0.5}       # 0.3 m past the change, then back before an event
  - {length: 52.0, speed: 0.5}
  - {length: 42.0, speed: 0.9}
  - {length: 55.0, speed: 0.6}
  - {wait: 1.0}
  - {length: 10.0, speed: 0.9}       # change 1, first crossing (1 -> 2)
  - {length: 22.0, speed: 0.7}
  - {length: 9.0, speed: 0.8}
  - {length: 16.2, speed: 0.5}
  - {length: 15.6, speed: 0.5}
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
