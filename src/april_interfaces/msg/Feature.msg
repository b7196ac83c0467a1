# A sensed geometric feature of a polyhedral object, in the SPmodel representation
# (Tardos 1991; Sagues & Montano): a frame attached to the feature, its estimated location
# in the world frame, and the covariance of the differential location e in the feature's own
# frame (x = x_hat (+) e, e ~ N(0, Cov(e))). Conventions: docs/interfaces.md, docs/spmodel.md.

uint8 VERTEX=0   # frame origin at the vertex; the three orientation components are free
uint8 EDGE=1     # frame x axis along the edge, origin at one sensed point
uint8 PLANE=2    # frame z axis along the outward normal, origin on the plane

# frame_id: the frame of the estimate, "world"; stamp: when the feature was computed.
std_msgs/Header header

# VERTEX, EDGE or PLANE.
uint8 kind

# Identifier of this feature, unique among the features one node publishes.
uint32 id

# The feature frame in header.frame_id (m, unit quaternion), with the ROS covariance: 6x6,
# row-major, over (x, y, z, rotation about X, rotation about Y, rotation about Z) of the
# header frame's fixed axes; m^2, m rad, rad^2. Components the feature leaves free (binding
# matrix) carry the free-direction variance of spmodel_covariance, transformed.
geometry_msgs/PoseWithCovariance pose

# Cov(e): 6x6 row-major covariance of the differential location
# e = (dpx, dpy, dpz, dpsi, dtheta, dphi) in the feature frame; m^2, m rad, rad^2.
float64[36] spmodel_covariance

# The sensed points the estimate was computed from, in header.frame_id (m).
geometry_msgs/Point[] support_points
