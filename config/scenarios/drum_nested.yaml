# Nested layers (issue 13): a grooved drum whose layers nest, each adding 0.87 d of radius, with
# 48.6 turns per layer (not whole) and a crossover of half a turn where the cable climbs; the
# configuration states neither (it gives a plain drum: pitch d, width / d = 50 turns). First
# crossings cannot be predicted better than the configured uncertainty; later ones must be
# sharp. Same trajectory as drum_recross.yaml (changes near 49.5 m and 17.9 m).
name: drum_nested
description: >-
  paper29 winch, grooved drum (layer pitch 0.87 d, 48.6 turns per layer, crossover 0.5 turn)
  holding 80 m at length 0, 2 mm jitter, 2 % misreads and misses, 1 % spurious
  pulses; identifies at 40 m on layer 1, then crosses the changes near 49.5 m and 17.9 m
  six times each, both ways.
config: paper29
seed: 15
rate: 1000
initial_length: 40.0
drum:
  # The axis of the first layer, m (as configured).
  base_radius: 0.1
  layer_pitch: 0.00348
  turns_per_layer: 48.6
  crossover: 0.5
  coiled_at_zero: 80.0
  path_length: 16.0
sensors: {rgb_noise: 6.0, jitter: 0.002, latency: 0.002, misread: 0.02, miss: 0.02,
          spurious: 0.01}
trajectory:
  - {length: 37.0, speed: 0.3}       # identification
  - {length: 57.0, speed: 0.7}       # change 0, first crossing (layer 1 -> 0)
  - {length: 42.0, speed: 0.7}       # back (0 -> 1)
  - {length: 56.0, speed: 0.8}
  - {length: 49.2, speed: 0.5}       # 0.3 m past the change, then back before an event
  - {length: 52.0, speed: 0.5}
  - {length: 42.0, speed: 0.9}
  - {length: 55.0, speed: 0.6}
  - {wait: 1.0}
  - {length: 10.0, speed: 0.9}       # change 1, first crossing (1 -> 2)
  - {length: 22.0, speed: 0.7}
  - {length: 9.0, speed: 0.8}
  - {length: 18.2, speed: 0.5}
  - {length: 17.6, speed: 0.5}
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
