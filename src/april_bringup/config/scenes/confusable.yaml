# A study's scene (april_bringup.study, april_bringup.placements): april_sim's default
# table, start and vision, and one object drawn per seed: one of the four models of
# models.yaml the fixed vision cannot tell apart and the frontal pair can sense
# (april_bringup.active.CONFUSABLE), in the demo's region, at any yaw: the demo's draw.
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
  models: [box, tall_box, ramp, chamfered_box]
  x: [0.56, 0.68]       # world x of the model frame, m
  y: [-0.10, 0.10]      # world y, m
  yaw: [deg(-180), deg(180)]
