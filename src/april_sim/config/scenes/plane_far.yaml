# An empty, light table: a plane 5 cm under the frontal sensors, the tool pointing down at
# x = 0.78 m (far the robot's base), for identifying the compliance loop's plant
# (april_control identify; docs/control.md).
table:
  centre: [0.65, 0.0]
  size: [0.60, 0.70]
  height: 0.20
  reflectance: 0.8

robot:
  # The tool at (0.78, 0.0, 0.25), pointing straight down, y at 75 deg from world x (with
  # y along world y the wrist is near its singularity here: condition number 29.5).
  initial_joints: [deg(11.09), deg(-38.91), deg(-41.83), deg(-71.82), deg(-27.57), deg(69.67)]

objects: []
