# An empty, light table: a plane 5 cm under the frontal sensors, the tool pointing down at
# x = 0.52 m (near the robot's base), for identifying the compliance loop's plant
# (april_control identify; docs/control.md).
table:
  centre: [0.65, 0.0]
  size: [0.60, 0.70]
  height: 0.20
  reflectance: 0.8

robot:
  # The tool at (0.52, 0.0, 0.25), pointing straight down, y along world y.
  initial_joints: [deg(16.77), deg(26.91), deg(-189.09), deg(0.0), deg(-17.82), deg(16.77)]

objects: []
