# A study's scene of several objects (april_bringup.study, april_bringup.placements):
# april_sim's default table, start and vision, and three objects drawn per seed: models
# of the study's library, any (draw.models omitted; with the packaged models.yaml, the
# four the fixed vision cannot tell apart among them), each next one 3 to 6 cm from one
# before it, and in a third of the scenes the first two touching (closer than the
# vision's resolution: one blob). Issue 26's bench: april_bringup.study --scene
# three_objects --seeds 0:100.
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
  resolution: 0.01      # m: objects closer are one blob

draw:                   # per seed: three objects, the first anywhere in x, y
  x: [0.50, 0.76]       # world x of every model frame, m
  y: [-0.20, 0.20]      # world y, m
  yaw: [deg(-180), deg(180)]
  count: 3
  gap: [0.03, 0.06]     # m, from an object drawn before
  touching: 0.33        # the share of scenes whose first two objects touch
