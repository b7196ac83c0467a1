# An empty, light table: a plane 5 cm under the frontal sensors, the tool pointing down at
# x = 0.78 m (far the robot's base), for identifying the compliance loop's plant
# (april_control identify; docs/control.md).
table:
  centre: [0.65, 0.0]
  size: [0.60, 0.70]
  height: 0.20
  reflectance: 0.8

robot:
  # The tool at (0.78, 0.0, 0.25), pointing straight down, y along world y.
  initial_joints: [deg(11.09), deg(6.59), deg(-132.78), deg(0.0), deg(-53.81), deg(11.09)]

objects: []
