# The six proximity readings of one control period, in one message: what the readings on
# /april/range/<sensor> (sensor_msgs/Range) say of one sample, taken at once, so that a
# client gets a whole sample in one callback instead of pairing six by stamp (the
# compliance controller reads these). Flat arrays: rclpy reads this in a fifth of the time
# six Range messages take (benchmarks/message_floor.py).
# stamp: the readings'; frame_id: empty (sensor i's frame is april_<sensors[i]>).
std_msgs/Header header

# The sensors, and each one's reading as its sensor_msgs/Range says it: range in m (REP
# 117: -inf under min_range, +inf no return, NaN no valid reading), variance in m^2.
string[] sensors
float32[] range
float32[] variance
