# An 8-winch, fully constrained 6-DOF robot the size of a large CDPR: frame 15 m x 10 m x 6 m,
# a pillar at each corner with an upper exit (6 m) and a lower exit (1 m); a 1 m cube platform.
# Crossed cables (as on IPAnema / CoGiRo): each upper cable goes to a platform corner on the
# other side in x, alternately a top and a bottom corner; each lower cable to a corner on the
# other side in y, alternately bottom and top. Chosen for the orientation's conditioning
# (doc/robot.md, "Choosing the 6-DOF layout"): on the demo path the pose's Cramer-Rao bound
# for 1 mm per cable (with geometry_sigma: 1.41 mm) is 2.3 mm and 2.5 mrad RMS, against
# 2.4 mm and 6.4 mrad for the earlier 1.0 x 0.6 x 0.4 m layout; no two cables come closer
# than 0.37 m on that path, and the tensions stay within [50, 1000] N along it.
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
  - {name: winch1, exit: [0.0, 0.0, 6.0], attachment: [0.5, -0.5, 0.5],
     stiffness: 1.0e+6, stiffness_sigma: 0.1, path_length: 16.0}
  - {name: winch2, exit: [15.0, 0.0, 6.0], attachment: [-0.5, -0.5, -0.5],
     stiffness: 1.0e+6, stiffness_sigma: 0.1, path_length: 16.0}
  - {name: winch3, exit: [15.0, 10.0, 6.0], attachment: [-0.5, 0.5, 0.5],
     stiffness: 1.0e+6, stiffness_sigma: 0.1, path_length: 16.0}
  - {name: winch4, exit: [0.0, 10.0, 6.0], attachment: [0.5, 0.5, -0.5],
     stiffness: 1.0e+6, stiffness_sigma: 0.1, path_length: 16.0}
  - {name: winch5, exit: [0.0, 0.0, 1.0], attachment: [-0.5, 0.5, -0.5],
     stiffness: 1.0e+6, stiffness_sigma: 0.1, path_length: 16.0}
  - {name: winch6, exit: [15.0, 0.0, 1.0], attachment: [0.5, 0.5, 0.5],
     stiffness: 1.0e+6, stiffness_sigma: 0.1, path_length: 16.0}
  - {name: winch7, exit: [15.0, 10.0, 1.0], attachment: [0.5, -0.5, -0.5],
     stiffness: 1.0e+6, stiffness_sigma: 0.1, path_length: 16.0}
  - {name: winch8, exit: [0.0, 10.0, 1.0], attachment: [-0.5, -0.5, 0.5],
     stiffness: 1.0e+6, stiffness_sigma: 0.1, path_length: 16.0}
