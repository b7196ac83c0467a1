# What the compliance controller did with one sample (the readings of one stamp), so the
# motion sequencer can see when the law could not act.

uint8 DISABLED=0          # compliance off: zero correction
uint8 ACTIVE=1            # dXc' = C (d_s - d_c) published
uint8 SATURATED=2         # published, scaled down to the correction limits
uint8 INVALID_READING=3   # a selected sensor read +-Inf, NaN or out of range: zero correction
uint8 MISSING_READING=4   # a selected sensor had no reading with this stamp: zero correction
uint8 STALE=5             # the sample is older than max_sample_age, or none came: zero correction

# stamp: the sample's (the ranges'); frame_id: "tool".
std_msgs/Header header

uint8 state
string detail

# The selected sensors and their errors d_s - d_c (m), NaN where there was no reading.
string[] sensors
float64[] errors

# The correction published for this sample (tool frame; m/s, rad/s).
geometry_msgs/Twist correction

# Samples handled since start, and how many of them gave a zero correction for bad data.
uint64 samples
uint64 zeroed
