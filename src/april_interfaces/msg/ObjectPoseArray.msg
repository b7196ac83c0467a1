# Ground truth of the scene's objects, for evaluation only. header.frame_id: "world".
std_msgs/Header header
ObjectPose[] objects
