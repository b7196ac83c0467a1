# The state of the robot controller (the simulator's, or a real driver's), every control
# period. A stop (SINGULARITY, JOINT_LIMIT, CONTACT, BAD_COMMAND) says why in `detail`.

uint8 IDLE=0          # no fresh command (none came, or the last is older than the timeout)
uint8 MOVING=1
uint8 SLOWED=2        # slowed near a singularity (Jacobian condition number past the lower threshold)
uint8 SINGULARITY=3   # stopped: the motion led into a singularity or out of the workspace
uint8 JOINT_LIMIT=4   # stopped: a joint would pass its position limit
uint8 CONTACT=5       # stopped: the robot touched something; latched until /april/sim/reset
uint8 BAD_COMMAND=6   # a command was refused (not finite, wrong frame); the robot stopped

# frame_id: "tool"; stamp: the time of the step this status describes.
std_msgs/Header header

uint8 state
string detail

# Control periods stepped since start.
uint64 step

# Contact events since start (a non-contact cell counts none).
uint32 contacts

# Condition number of the geometric Jacobian, and the velocity scale applied for it (0-1).
float64 jacobian_condition
float64 velocity_scale

# The twist received for this period, Xc' = Xs' + dXc' (tool frame; m/s, rad/s), and the
# twist that acted after the controller's delay and lag.
geometry_msgs/Twist commanded
geometry_msgs/Twist applied
