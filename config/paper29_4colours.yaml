# The paper29 winch (same mast, spacings and drum: see paper29.yaml for every key) with a
# fourth colour, yellow, and a 29-mark sequence of 4 colours designed for noisy colour
# sensors: found by
#   cable-vernier optimize-sequence --config paper29_4colours.yaml --colors 4 \
#       --objective noisy --draws 0 --iterations 2000 --step 0.02 --seed 1
# starting from a copy of this file holding paper29's 3-colour sequence. Every window of 3
# colours is still unique, so the window method works unchanged; a fourth colour makes
# each detection worth more against the whole-mark-shift competitors (README, "Sequence
# design"). The sensors must tell yellow from the other three.
name: paper29_4colours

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
  sequence: '23231312411212243442331134332'
  # n: colours one sensor must see in a row to identify a mark (section 3). Every window of
  # n successive colours must be unique on the cable. Default 3.
  window: 3
  # b: distance from mark K to the attachment point B. m. Default height - sensor_spacing,
  # the paper's choice that makes eq. (4) start at rho = 0.
  dead_length: 12.6
  # Width of one mark along the cable. m. Default 0.02; must be below mark_spacing.
  mark_width: 0.02

drum:
  # Radius of the bare drum to the axis of the first layer of cable. m. Default 0.1.
  radius: 0.1
  # Encoder counts per drum revolution. Default 4096.
  counts_per_rev: 4096
  # Cable diameter: each layer adds one diameter to the coiling radius. m. Default 0.004.
  cable_diameter: 0.004
  # Axial width of the drum available for cable (turns per layer = width / diameter). m.
  # Default 0.2.
  width: 0.2

# Colours of the marks: id (used in cable.sequence, 1..254; 0 means no mark), a name and
# the nominal RGB reading (0..255 each) of a sensor facing such a mark.
palette:
  - {id: 1, name: red, rgb: [200, 40, 40]}
  - {id: 2, name: green, rgb: [40, 180, 60]}
  - {id: 3, name: blue, rgb: [40, 60, 200]}
  - {id: 4, name: yellow, rgb: [220, 200, 40]}
