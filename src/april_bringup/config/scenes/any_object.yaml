# A study's scene (april_bringup.study, april_bringup.placements): april_sim's default
# table, start and vision, and one object drawn per seed instead of objects given: a
# model of the study's library, any (draw.models omitted), in the demo's region, at any
# yaw. With --models lookalikes: the ten look-alikes, random placements.
table:
  centre: [0.65, 0.0]   # world x, y of the table top's centre
  size: [0.50, 0.70]    # along world x, y
  height: 0.20          # world z of the table top
  thickness: 0.04
  reflectance: 0.35     # a dark top: the infrared sensors see it only up to ~18 cm

robot:
  # The tool 0.40 m up at (0.65, -0.05), pointing straight down, y along world y.
  initial_joints: [deg(8.91), deg(35.93), deg(-172.03), deg(0.0), deg(-43.90), deg(8.91)]

vision:
  rate: 2.0             # Hz
  position_std: 0.005   # m, per footprint axis
  yaw_std: deg(2)
  size_std: 0.005       # m, on the footprint's length and width

draw:                   # per seed: a model, uniformly, and its place and yaw, uniform
  x: [0.56, 0.68]       # world x of the model frame, m
  y: [-0.10, 0.10]      # world y, m
  yaw: [deg(-180), deg(180)]
