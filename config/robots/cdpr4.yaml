# The demo's robot (cable-vernier demo): 4 winches at the top corners of a 20 m x 20 m x 15 m
# frame, a translating platform with its attachments at the corners of a 1 m square.
# Every key: doc/robot.md.
name: cdpr4
model: translational          # 3 DOF: the platform translates, never turns
gravity: 9.81                 # m/s^2, along -z
geometry_sigma: 0.001         # m, uncertainty of each exit and attachment point
platform:
  mass: 40.0                  # kg
  centre_of_mass: [0.0, 0.0, 0.0]   # m, platform frame
  home: [10.0, 10.0, 5.0]     # m, where the forward kinematics starts
tension: {min: 20.0, max: 5000.0}   # N
winches:
  - {name: winch1, exit: [0.0, 0.0, 15.0], attachment: [-0.5, -0.5, 0.0],
     stiffness: 1.0e6, stiffness_sigma: 0.1, path_length: 16.0}
  - {name: winch2, exit: [20.0, 0.0, 15.0], attachment: [0.5, -0.5, 0.0],
     stiffness: 1.0e6, stiffness_sigma: 0.1, path_length: 16.0}
  - {name: winch3, exit: [20.0, 20.0, 15.0], attachment: [0.5, 0.5, 0.0],
     stiffness: 1.0e6, stiffness_sigma: 0.1, path_length: 16.0}
  - {name: winch4, exit: [0.0, 20.0, 15.0], attachment: [-0.5, 0.5, 0.0],
     stiffness: 1.0e6, stiffness_sigma: 0.1, path_length: 16.0}
