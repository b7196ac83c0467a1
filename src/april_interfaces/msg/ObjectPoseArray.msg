# Where the scene's objects are: the simulator's ground truth (for evaluation only), or
# the recognition's current answer (/april/objects). header.frame_id: "world".
std_msgs/Header header
ObjectPose[] objects
