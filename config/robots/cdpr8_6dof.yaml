# An 8-winch, fully constrained 6-DOF robot the size of a large CDPR: frame 15 m x 10 m x 6 m,
# a pillar at each corner with an upper exit (6 m) and a lower exit (0.5 m); a 1.0 x 0.6 x
# 0.4 m platform, the upper cables on its top corners, the lower ones on its bottom corners,
# crossed (each cable to the platform corner on the other side of its pillar's diagonal).
# Every key: doc/robot.md.
name: cdpr8_6dof
model: pose                   # 6 DOF: position and orientation
gravity: 9.81
geometry_sigma: 0.001         # m
platform:
  mass: 30.0                  # kg
  centre_of_mass: [0.0, 0.0, -0.05]   # m, platform frame
  home: [7.5, 5.0, 3.0]
tension: {min: 50.0, max: 1000.0}    # N
winches:
  - {name: winch1, exit: [0.0, 0.0, 6.0], attachment: [0.5, -0.3, 0.2],
     stiffness: 1.0e+6, stiffness_sigma: 0.1, path_length: 16.0}
  - {name: winch2, exit: [15.0, 0.0, 6.0], attachment: [-0.5, -0.3, 0.2],
     stiffness: 1.0e+6, stiffness_sigma: 0.1, path_length: 16.0}
  - {name: winch3, exit: [15.0, 10.0, 6.0], attachment: [-0.5, 0.3, 0.2],
     stiffness: 1.0e+6, stiffness_sigma: 0.1, path_length: 16.0}
  - {name: winch4, exit: [0.0, 10.0, 6.0], attachment: [0.5, 0.3, 0.2],
     stiffness: 1.0e+6, stiffness_sigma: 0.1, path_length: 16.0}
  - {name: winch5, exit: [0.0, 0.0, 0.5], attachment: [-0.5, 0.3, -0.2],
     stiffness: 1.0e+6, stiffness_sigma: 0.1, path_length: 16.0}
  - {name: winch6, exit: [15.0, 0.0, 0.5], attachment: [0.5, 0.3, -0.2],
     stiffness: 1.0e+6, stiffness_sigma: 0.1, path_length: 16.0}
  - {name: winch7, exit: [15.0, 10.0, 0.5], attachment: [0.5, -0.3, -0.2],
     stiffness: 1.0e+6, stiffness_sigma: 0.1, path_length: 16.0}
  - {name: winch8, exit: [0.0, 10.0, 0.5], attachment: [-0.5, -0.3, -0.2],
     stiffness: 1.0e+6, stiffness_sigma: 0.1, path_length: 16.0}
