# The demo's scene of several objects (make demo SCENE=three_lookalikes; april_bringup.
# demo --scene): april_sim's default table, start and vision, and three objects in a
# row along world y: a box and, 5 cm beyond its end, a chamfered box (look-alikes: the
# fixed vision sees one footprint for both; what tells them apart is along their long
# sides, left free), and a block pushed against the box's other end, 4 mm from it
# (closer than the vision's resolution: the box and the block are one blob).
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

objects:                # model frames in world (m, rad)
  - {name: box_1, model: box, x: 0.62, y: -0.04, yaw: deg(90)}
  - {name: chamfered_box_2, model: chamfered_box, x: 0.62, y: 0.17, yaw: deg(90)}
  - {name: block_3, model: block, x: 0.62, y: -0.154, yaw: 0.0}
