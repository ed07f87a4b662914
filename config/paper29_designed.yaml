# The paper29 winch (same mast, spacings, drum and colours: see paper29.yaml for every key)
# with a mark sequence designed for noisy colour sensors: found by
#   cable-vernier optimize-sequence --config paper29 --objective noisy --draws 0 \
#       --iterations 1500 --step 0.02 --seed 1
# It is another linearised De Bruijn sequence (3 colours, window 3), so the window method
# still identifies a mark from 3 colours; the robust filter's whole-mark-shift competitors
# differ from the truth sooner along the cable (README, "Sequence design").
name: paper29_designed

mast:
  # h: height of the mast from its base (sensor 1 side) to the cable exit point A. m.
  height: 15.0
  # dm: distance between successive colour sensors; sensor k sits at k*dm from the base.
  # m. Required; must not exceed mast.height.
  sensor_spacing: 2.4
  # kmax: number of sensors, sensor 1 lowest. Default floor(height / sensor_spacing).
  sensors: 6

cable:
  # dc: distance between successive marks on the cable. m. Required.
  mark_spacing: 2.0
  # Colour id of marks 1..K; mark K is the one nearest the platform attachment B.
  # Digits (ids 1-9) or a list of ids; every id must be in the palette.
  sequence: '33212313111322323312221121333'
  # n: colours one sensor must see in a row to identify a mark (section 3). Every window of
  # n successive colours must be unique on the cable. Default 3.
  window: 3
  # b: distance from mark K to the attachment point B. m. Default height - sensor_spacing,
  # the paper's choice that makes eq. (4) start at rho = 0.
  dead_length: 12.6
  # Width of one mark along the cable. m. Default 0.02; must be below mark_spacing.
  mark_width: 0.02

drum:
  # The radius, in one of two conventions named by the key (exactly one of them; a bare
  # `radius` is refused as ambiguous):
  #   first_layer_radius: from the drum axis to the AXIS of the first layer of cable. m.
  #   bare_radius: from the drum axis to the drum SURFACE, m; needs cable_diameter, the
  #     first layer's axis is then bare_radius + cable_diameter / 2.
  first_layer_radius: 0.1
  # Encoder counts per drum revolution. Default 4096.
  counts_per_rev: 4096
  # Cable diameter. m. Default 0.004 (required with bare_radius).
  cable_diameter: 0.004
  # Axial width of the drum available for cable. m. Default 0.2.
  width: 0.2
  # Radius added by each layer of cable. m. Default cable_diameter (a plain drum); about
  # 0.87 * cable_diameter when the layers nest in the grooves of the one below. Allowed
  # 0.85 .. 1.2 cable diameters. A starting value: the estimator fits it from the events.
  # layer_pitch: 0.004
  # Turns in one layer, any real number (the layer's last turn may be partial). Default
  # width / cable_diameter; at most that + 1. A starting value, fitted like layer_pitch.
  # turns_per_layer: 50
  # Turns over which the cable climbs from one layer to the next (crossover zone). turn.
  # Default 0.25; 0 .. 1.
  # crossover: 0.25

# Colours of the marks: id (used in cable.sequence, 1..254; 0 means no mark), a name and
# the nominal RGB reading (0..255 each) of a sensor facing such a mark.
palette:
  - {id: 1, name: red, rgb: [200, 40, 40]}
  - {id: 2, name: green, rgb: [40, 180, 60]}
  - {id: 3, name: blue, rgb: [40, 60, 200]}
