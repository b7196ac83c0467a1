# The hypotheses alive at one time, best first. header.frame_id: "world".
std_msgs/Header header
ObjectHypothesis[] hypotheses

# How many sensed features they explain (or leave as spurious), and the interpretation
# tree nodes expanded to find them.
uint32 features
uint64 nodes_expanded
