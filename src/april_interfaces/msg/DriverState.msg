# What the robot's driver reports of one control period, in one message, for a client
# that needs it together (the sensing server reads these): the readings of /april/ranges,
# the tool pose of /april/tool_pose, the state of /april/robot_status, the joints of
# /joint_states and the gripper's opening, all of the same step. Flat fields: rclpy reads
# it in a fraction of the time the nine messages take (benchmarks/message_floor.py).
# stamp: the step's; frame_id: empty (each field says its frame).
std_msgs/Header header

# The proximity readings (their header as the message's).
RangeSample ranges

# The tool pose as the robot reports it, in "world" (m), and the positioning error's
# covariance (geometry_msgs/PoseWithCovariance's: row-major, x y z and the rotation about
# the world's X Y Z axes; m^2, rad^2).
geometry_msgs/Pose tool_pose
float64[36] tool_pose_covariance

# The robot controller's state and why (april_interfaces/RobotStatus's state and detail).
uint8 robot_state
string robot_detail

# puma_joint_1..6 in that order, rad (the positions of /joint_states).
float64[] joint_position

# The gripper's opening (m): the distance between the fingers' inner faces, where they are
# this step (they move towards what /april/set_gripper last accepted, at a finite speed).
# A driver whose fingers do not move reports its fixed opening.
float64 gripper_opening
