# Variant of paper29_60m.yaml (issue 13): the drum exactly as configured, but the mast and
# the cable built with ordinary tolerances: sensors mounted up to 4 mm from k dm, marks printed
# up to 3 mm from their nominal places, and colour flicker (5 % of the samples facing a mark
# read another colour, drawn per sample, at rest too). The estimator is told the drum but not
# the offsets; it learns them from the events.
# Base scenario: accuracy benchmark scenario (issue 4): the paper29 winch (config/paper29.yaml: 29 marks every
# 2 m, 6 sensors every 2.4 m, drum radius 0.1 m, 4 mm cable, 50 turns per layer ~ 31.4 m of
# cable in layer 0) on a 60 m working range with a two-layer drum. Keys: meaning, unit, default.
name: paper29_60m_tolerances
description: >-
  paper29 winch with sensors up to 4 mm off, marks with up to 3 mm print errors, 5 % per-sample
  colour flicker and the drum as configured; otherwise as paper29_60m: cable length 2-60 m on a two-layer drum, 4096-count 16-bit encoder, 2 mm event
  jitter, 2 % misreads, 2 % misses, 1 % spurious pulses; coils and pays out over the whole
  range with stops and reversals (some between two events).
# Winch configuration (name in config/ or path).
config: paper29
# Seed of every random draw of the simulator. Default 0.
seed: 29
# Sample rate of the scripted run (encoder and colour readings), Hz. Default 1000.
rate: 1000
# True cable length at power-up, m (unknown to the estimator). Default 30.
initial_length: 30.0
# Drum limits: rad/s and rad/s^2. Defaults 15 and 20.
max_velocity: 15.0
max_acceleration: 20.0
# Width of the encoder counter in bits (the count wraps at 2**bits). Default 16.
encoder_bits: 16

# The real drum. Values not given are the nominal ones of the winch configuration.
drum:
  # Relative error of the real bare-drum radius against the configured first-layer radius. Default 0.
  radius_error: 0.0
  # Radius added by each layer, m: less than the 4 mm cable diameter because a layer nests in
  # the grooves of the one below. Default: the cable diameter.
  layer_pitch: 0.004
  # Turns that really fit in a layer (the config's width / diameter says 50). Default: that.
  turns_per_layer: 50.0
  # Turns over which the radius climbs at the start of a layer (cross-over). Default 0.25.
  crossover: 0.25
  # Cable on the drum when the length is 0, m: with a 60 m length, 2 m stay on layer 0, and
  # at 2 m about 60 m are coiled, in layer 1 (layer 0 holds ~31 m). Default 62.
  coiled_at_zero: 62.0
  # Cable from the drum to the exit point A at the mast top, m. Default 16.
  path_length: 16.0

sensors:
  # Standard deviation of every RGB channel, counts. Default 6.
  rgb_noise: 6.0
  # Reading of the plain (dark) cable. Default [25, 25, 25].
  background: [25, 25, 25]
  # Width of a sensor's field of view along the cable, m. Default 0.004.
  spot: 0.004
  # Standard deviation of the detected mark position along the cable, m. Default 0.002.
  jitter: 0.002
  # The readings show the cable this many seconds ago. Default 0.
  latency: 0.002
  # Probabilities per mark passage: another palette colour; not seen; an extra pulse between
  # two marks. Defaults 0.
  misread: 0.02
  miss: 0.02
  spurious: 0.01

# Cable strain: static + amplitude * sin(2 pi t / period). Defaults 0, 0, 60 s.
strain: {static: 0.0, amplitude: 0.0, period: 60.0}

# Sensor failures: [{sensor, mode: dead|stuck, start, end (s, default never), colour}].
failures: []

# Scripted trajectory: {length: m, speed: m/s} moves the cable to a length, {wait: s} stays,
# {velocity: rad/s, duration: s} turns the drum at a constant velocity.
# Build tolerances (m): sensor k sits at k dm + o_k, mark k1 at (K - k1) dc + b + m_k1 from B,
# each drawn uniformly within the bound (lists sensor_offsets / mark_errors give them one by
# one); flicker: probability per sample that a sensor facing a mark reads another colour.
tolerances:
  sensor_offset_max: 0.004
  mark_error_max: 0.003
  flicker: 0.05

trajectory:
  - {length: 28.0, speed: 0.3}       # coil: identification happens here
  - {length: 58.0, speed: 0.8}
  - {wait: 2.0}
  - {length: 45.0, speed: 1.0}
  - {length: 45.25, speed: 0.2}      # reversals between two events
  - {length: 45.05, speed: 0.2}
  - {length: 52.0, speed: 0.6}
  - {length: 3.0, speed: 1.0}        # through the layer change into layer 1
  - {wait: 3.0}
  - {length: 20.0, speed: 0.5}
  - {length: 15.0, speed: 0.5}
  - {length: 40.0, speed: 0.9}       # back across the layer change
  - {wait: 1.0}
  - {length: 29.0, speed: 0.4}       # stop and reverse right at the layer change
  - {length: 31.0, speed: 0.4}
  - {length: 25.0, speed: 0.7}
  - {length: 58.0, speed: 1.0}
  - {length: 10.0, speed: 0.8}
  - {length: 35.0, speed: 0.6}

# What the integrator tells the estimator (EstimatorParams): the drum is right here; the
# mast and cable tolerances are learned from the default priors (estimator.sensor_offset_sigma
# 2 mm, estimator.mark_error_sigma 1.5 mm).
estimator:
  coiled_at_zero: 62.0
  path_length: 16.0
  colour_latency: 0.002
  misread: 0.02
  miss: 0.02
  spurious: 0.01
  event_sigma: 0.002
