# The default APRIL scene: one object of each model of the library on the table, in front
# of the PUMA 560 (world = the robot's base frame on the floor; m, rad, deg(...) allowed).
table:
  centre: [0.65, 0.0]   # world x, y of the table top's centre
  size: [0.50, 0.70]    # along world x, y
  height: 0.20          # world z of the table top
  thickness: 0.04
  reflectance: 0.35     # a dark top: the infrared sensors see it only up to ~18 cm

robot:
  # The tool 0.40 m up at (0.65, -0.05), pointing straight down, y along world y.
  initial_joints: [deg(8.91), deg(35.93), deg(-172.03), deg(0.0), deg(-43.90), deg(8.91)]

objects:
  - {name: box_1, model: box, x: 0.62, y: -0.05, yaw: deg(20)}
  - {name: wedge_1, model: wedge, x: 0.72, y: 0.16, yaw: deg(-30)}
  - {name: l_block_1, model: l_block, x: 0.55, y: -0.27, yaw: deg(75)}

vision:
  rate: 2.0             # Hz
  position_std: 0.005   # m, per footprint axis
  yaw_std: deg(2)
  size_std: 0.005       # m, on the footprint's length and width
  resolution: 0.01      # m: objects closer than this are one blob, one footprint
