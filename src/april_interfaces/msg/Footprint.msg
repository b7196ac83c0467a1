# The planar footprint of one object as the cell's fixed 2D vision sees it: where it stands
# on the table, without height or identity. Recognition starts from it.

# frame_id: "world" (the table plane is z = table height, x and y span it).
std_msgs/Header header

# Identifier of the blob within one image, not an object identity.
uint32 id

# Footprint location: position of its centroid (m), and the direction of its principal axis
# about world Z (rad, in (-pi/2, pi/2]): from above, a direction and its opposite look the
# same, so an object whose model frame has yaw a or a + pi gives this yaw.
float64 x
float64 y
float64 yaw

# 3x3 row-major covariance of (x, y, yaw); m^2, m rad, rad^2.
float64[9] covariance

# The footprint's extent (m): its length along the principal axis and its width across it
# (the model frame's x and y extents of its base), and their standard deviation (m; 0 when
# the vision does not measure them); its area (m^2), with the standard deviation that
# size_std gives it (an L or a T covers less of its extent than a rectangle).
float64 length
float64 width
float64 area
float64 size_std

# Where the middle of its length lies from its centroid, along the principal axis in the
# direction of yaw (m; measured with the size, with the standard deviation size_std / 2,
# the mean of its two ends' errors; 0 when the size is not measured). An L's centroid is
# off its middle; two objects seen as one blob put it nearer the larger.
float64 middle
