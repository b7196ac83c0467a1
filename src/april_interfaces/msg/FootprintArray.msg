# The footprints of one image of the fixed 2D vision. header.frame_id: "world".
std_msgs/Header header
Footprint[] footprints
