# The hypotheses alive at one time, best first. header.frame_id: "world".
std_msgs/Header header
ObjectHypothesis[] hypotheses
