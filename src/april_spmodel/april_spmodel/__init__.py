"""SPmodel geometry: locations with uncertainty for sensing and recognition.

A pure numpy library (no rclpy, no pybullet) following Sagüés & Montano, "Active sensing
strategies with non-contact compliant motions for constraint based recognition"
("Representing 3-D object geometric features", "Proximity sensor model", "Estimating
location of features", Appendix), the compounding of Smith, Self & Cheeseman (1988) and
the SPmodel of Tardós (1991-92) with binding matrices. Read it as ``import april_spmodel
as sp``: every public name of its modules is here.

Conventions
-----------
Location vector
    ``x = (px, py, pz, psi, theta, phi)``, shape (6,): the origin of a frame F in a
    reference frame W (m) and the angles (rad) of ``R = Rz(phi) Ry(theta) Rx(psi)``, the
    rotation whose columns are F's axes in W. ``theta`` (pitch) in [-pi/2, pi/2]; the
    angles are singular at ``theta = +-pi/2`` (the x axis of F along W's z).
Composition
    ``oplus(x1, x2)`` is the location of frame 3 in frame 1 when ``x1`` locates frame 2
    in frame 1 and ``x2`` frame 3 in frame 2 (``T1 @ T2`` of homogeneous matrices);
    ``ominus(x)`` the location of frame 1 in frame 2 (``inv(T)``).
Differential location
    ``e = (dpx, dpy, dpz, dpsi, dtheta, dphi)``: a small location of the true frame in the
    estimated one, so that ``x = x_hat (+) e`` with ``e ~ N(0, Cov(e))``, in the frame's
    own axes (m, rad). Every covariance this library takes or returns is such a
    ``Cov(e)``, shape (6, 6), unless it says otherwise.
ROS pose covariance
    ``geometry_msgs/PoseWithCovariance.covariance`` is ``A Cov(e) A^T`` with
    ``A = diag(R, R)`` (``to_pose_with_covariance``, ``from_pose_with_covariance``).
Binding matrix
    The rows of the identity that select the components of ``e`` a feature determines
    (Tardós): a vertex binds ``dpx dpy dpz``; an edge (x along it) ``dpy dpz dtheta
    dphi``; a plane (z along its outward normal) ``dpz dpsi dtheta``. The other
    components are the feature's degrees of freedom; their variances are not meaningful.

Modules
-------
``validation`` (the input checks), ``rotations`` (matrices, angles, quaternions, rotation
vectors), ``locations`` (compounding and its Jacobians), ``poses`` (ROS pose covariance),
``sensor`` (eq. 7), ``features`` (edges, pairs, planes, vertices), ``fusion`` (binding
matrices, the EKF, NEES), ``constraints`` (between features); ``_testing`` holds the
helpers of the tests (random locations, numeric Jacobians, NEES bounds).

Bad input (a wrong shape, NaN or infinity, a covariance that is not symmetric positive
semi-definite, a pitch of +-90 deg where a Jacobian of the angles is needed, coincident
points, non-parallel features for a distance) raises ``ValueError`` saying which.
"""

from april_spmodel.constraints import (
    PARALLEL_TOLERANCE,
    Constraint,
    angle_between_edge_and_plane,
    angle_between_edges,
    angle_between_planes,
    distance_between_parallel_edges,
    distance_between_parallel_planes,
    distance_between_points,
    distance_from_line,
    distance_from_plane,
    edge_length,
    misalignment_between_edge_and_normal,
    misalignment_between_edges,
    misalignment_between_planes,
    offset_from_line,
)
from april_spmodel.features import (
    BOUND_COMPONENTS,
    EDGE,
    KIND_NAMES,
    PLANE,
    VERTEX,
    edge_from_points,
    edge_jacobians,
    frame_from_point_pair,
    plane_from_frames,
    vertex_from_features,
)
from april_spmodel.fusion import (
    Fusion,
    binding_matrix,
    bound_error,
    bound_errors,
    ekf_fuse,
    hypothesis_distances,
    nees,
    symmetric_alternative,
)
from april_spmodel.locations import (
    HALF_TURN_X,
    HALF_TURN_Z,
    QUARTER_TURN_Z,
    differential_jacobian,
    differential_jacobians,
    j1_oplus,
    j2_oplus,
    j_ominus,
    location_to_matrix,
    matrix_to_location,
    move_frame,
    move_frames,
    ominus,
    oplus,
    point_position_jacobian,
)
from april_spmodel.poses import (
    covariance_to_ros,
    from_pose_with_covariance,
    to_pose_with_covariance,
)
from april_spmodel.rotations import (
    angles_to_rotation,
    quaternion_to_rotation,
    rotation_to_angles,
    rotation_to_quaternion,
    rotation_vector,
    rotation_vector_to_matrix,
    skew,
)
from april_spmodel.sensor import sensed_frame, sensor_point
from april_spmodel.validation import (
    COVARIANCE_TOLERANCE,
    SINGULAR_COS,
    check_array,
    check_covariance,
    check_location,
    check_not_singular,
)

__all__ = [
    "BOUND_COMPONENTS", "COVARIANCE_TOLERANCE", "Constraint", "EDGE", "Fusion", "HALF_TURN_X",
    "HALF_TURN_Z", "KIND_NAMES", "PARALLEL_TOLERANCE", "PLANE", "QUARTER_TURN_Z",
    "SINGULAR_COS", "VERTEX", "angle_between_edge_and_plane", "angle_between_edges",
    "angle_between_planes",
    "angles_to_rotation", "binding_matrix", "bound_error", "bound_errors", "check_array",
    "check_covariance",
    "check_location", "check_not_singular", "covariance_to_ros", "differential_jacobian",
    "differential_jacobians",
    "distance_between_parallel_edges", "distance_between_parallel_planes",
    "distance_between_points", "distance_from_line", "distance_from_plane", "edge_from_points",
    "edge_jacobians", "edge_length", "ekf_fuse", "frame_from_point_pair",
    "hypothesis_distances",
    "from_pose_with_covariance", "j1_oplus", "j2_oplus", "j_ominus", "location_to_matrix",
    "matrix_to_location", "misalignment_between_edge_and_normal",
    "misalignment_between_edges", "misalignment_between_planes", "move_frame",
    "move_frames", "nees",
    "offset_from_line", "ominus", "oplus", "plane_from_frames",
    "point_position_jacobian", "quaternion_to_rotation", "rotation_to_angles",
    "rotation_to_quaternion", "rotation_vector", "rotation_vector_to_matrix", "sensed_frame",
    "sensor_point", "skew", "symmetric_alternative", "to_pose_with_covariance",
    "vertex_from_features",
]
