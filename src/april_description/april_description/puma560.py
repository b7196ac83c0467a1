"""PUMA 560 kinematics from the standard Denavit-Hartenberg table (pure numpy).

The table is that of Corke's Robotics Toolbox model (``mdl_puma560``), with the pedestal
in ``d1`` so that the base frame is on the floor under the robot: link ``i`` turns about
the z axis of DH frame ``i-1``, and

    ``T_{i-1,i}(q_i) = Rz(q_i) Tz(d_i) Tx(a_i) Rx(alpha_i)``.

Frames: ``base`` is DH frame 0 (z up, on the floor, REP 103); the flange is DH frame 6, at
the wrist centre (``d6 = 0``). Units: m, rad, kg, kg m^2.
"""

import numpy as np

import april_spmodel as sp
from april_description.arrays import finite_vector

JOINT_NAMES = tuple(f"puma_joint_{i}" for i in range(1, 7))

#: Standard DH parameters per link: d (m), a (m), alpha (rad).
DH_D = np.array([0.67183, 0.0, 0.15005, 0.4318, 0.0, 0.0])
DH_A = np.array([0.0, 0.4318, 0.0203, 0.0, 0.0, 0.0])
DH_ALPHA = np.radians([90.0, 0.0, -90.0, 90.0, -90.0, 0.0])

#: The shoulder (the second joint's axis meets the first's), in base (m).
SHOULDER = np.array([0.0, 0.0, DH_D[0]])


def outer_reach(tool: float) -> float:
    """A bound on how far (m) from SHOULDER a tool point ``tool`` m out from the flange
    can be: the upper arm, the forearm to the wrist centre, the shoulder's offset and the
    tool in one straight line (no pose reaches farther)."""
    return float(DH_A[1] + np.hypot(DH_A[2], DH_D[3]) + DH_D[2] + tool)


#: Joint position limits (rad), lower and upper, in this DH convention: the PUMA 560's
#: published ones, -160..160, -45..225, -225..45, -110..170, -100..100, -266..266 deg, as
#: Corke's Robotics Toolbox for Python gives them (roboticstoolbox-python 1.5.0,
#: models.DH.Puma560, after Wang & Chen, "A combined optimization method for solving the
#: inverse kinematics problem", IEEE Trans. Robotics and Automation 7(4), 1991).
JOINT_LOWER = np.radians([-160.0, -45.0, -225.0, -110.0, -100.0, -266.0])
JOINT_UPPER = np.radians([160.0, 225.0, 45.0, 170.0, 100.0, 266.0])

#: Link masses (kg), centres of mass in DH frame i (m), principal inertias about the centre
#: of mass along DH frame i's axes (kg m^2): Corke's mdl_puma560.
LINK_MASSES = np.array([0.0, 17.4, 4.8, 0.82, 0.34, 0.09])
LINK_COMS = np.array([
    [0.0, 0.0, 0.0],
    [-0.3638, 0.006, 0.2275],
    [-0.0203, -0.0141, 0.070],
    [0.0, 0.019, 0.0],
    [0.0, 0.0, 0.0],
    [0.0, 0.0, 0.032],
])
LINK_INERTIAS = np.array([
    [0.0, 0.35, 0.0],
    [0.13, 0.524, 0.539],
    [0.066, 0.086, 0.0125],
    [1.8e-3, 1.3e-3, 1.8e-3],
    [0.3e-3, 0.4e-3, 0.3e-3],
    [0.15e-3, 0.15e-3, 0.04e-3],
])


def check_joints(q) -> np.ndarray:
    """Joint positions as an array of shape (6,), refusing other shapes and non-finite values."""
    return finite_vector(q, 6, "joint positions")


def dh_fixed_part(i: int) -> np.ndarray:
    """``Tz(d_i) Tx(a_i) Rx(alpha_i)`` of link ``i`` (0-based), shape (4, 4)."""
    ca, sa = np.cos(DH_ALPHA[i]), np.sin(DH_ALPHA[i])
    return np.array([
        [1.0, 0.0, 0.0, DH_A[i]],
        [0.0, ca, -sa, 0.0],
        [0.0, sa, ca, DH_D[i]],
        [0.0, 0.0, 0.0, 1.0],
    ])


#: ``dh_fixed_part`` of every link, shape (6, 4, 4).
DH_FIXED = np.array([dh_fixed_part(i) for i in range(6)])


def dh_transforms(q) -> np.ndarray:
    """The DH products ``T_{i-1,i}(q_i) = Rz(q_i) dh_fixed_part(i)`` of every link at once,
    shape (6, 4, 4): ``Rz(q_i)`` mixes the first two rows of the fixed part and keeps the
    last two."""
    c, s = np.cos(q)[:, None], np.sin(q)[:, None]
    t = DH_FIXED.copy()
    t[:, 0] = c * DH_FIXED[:, 0] - s * DH_FIXED[:, 1]
    t[:, 1] = s * DH_FIXED[:, 0] + c * DH_FIXED[:, 1]
    return t


def link_frames(q) -> np.ndarray:
    """DH frames 0..6 in the base frame.

    Parameters
    ----------
    q : array-like, shape (6,)
        Joint positions (rad).

    Returns
    -------
    numpy.ndarray, shape (7, 4, 4)
        ``frames[i]`` is DH frame ``i`` in ``base``; ``frames[6]`` is the flange.
    """
    q = check_joints(q)
    key = q.tobytes()
    if key == _last_frames[0]:      # the simulator's Jacobian at the pose it just reported
        return _last_frames[1].copy()
    links = dh_transforms(q)
    frames = np.empty((7, 4, 4))
    frames[0] = np.eye(4)
    for i in range(6):
        frames[i + 1] = frames[i] @ links[i]
    _last_frames[:] = key, frames.copy()
    return frames


#: The joints (their bytes) and frames of the last ``link_frames``: a control step asks for
#: the frames at one configuration twice (the tool pose it reports, then the Jacobian).
_last_frames = [b"", None]


def forward_kinematics(q, flange_to_tool=None) -> np.ndarray:
    """Location of the tool (or the flange) in the base frame.

    Parameters
    ----------
    q : array-like, shape (6,)
        Joint positions (rad).
    flange_to_tool : array-like, shape (4, 4), optional
        The tool frame in the flange frame; the flange itself if omitted.

    Returns
    -------
    numpy.ndarray, shape (4, 4)
        Homogeneous transform of the tool frame in ``base`` (m).
    """
    flange = link_frames(q)[6]
    return flange if flange_to_tool is None else flange @ np.asarray(flange_to_tool)


def jacobian(q, flange_to_tool=None) -> tuple:
    """Geometric Jacobian of the tool point and the tool's pose.

    Parameters
    ----------
    q : array-like, shape (6,)
        Joint positions (rad).
    flange_to_tool : array-like, shape (4, 4), optional
        The tool frame in the flange frame.

    Returns
    -------
    jac : numpy.ndarray, shape (6, 6)
        Maps joint velocities (rad/s) to the tool's twist ``(v, w)`` in the *base* frame's
        axes: linear velocity of the tool origin (m/s), angular velocity (rad/s).
    tool : numpy.ndarray, shape (4, 4)
        The tool frame in ``base``, which the Jacobian was computed at.
    """
    frames = link_frames(q)
    tool = frames[6] if flange_to_tool is None else frames[6] @ np.asarray(flange_to_tool)
    z = frames[:6, :3, 2]
    arm = tool[:3, 3] - frames[:6, :3, 3]
    jac = np.empty((6, 6))
    # z_i x arm_i, row by row (numpy's cross costs more than the rest of the Jacobian).
    jac[0] = z[:, 1] * arm[:, 2] - z[:, 2] * arm[:, 1]
    jac[1] = z[:, 2] * arm[:, 0] - z[:, 0] * arm[:, 2]
    jac[2] = z[:, 0] * arm[:, 1] - z[:, 1] * arm[:, 0]
    jac[3:] = z.T
    return jac, tool


def condition(q, flange_to_tool=None) -> float:
    """The condition number of the geometric Jacobian at ``q`` (rad): how near a
    singularity the arm is (1 far from one, growing without bound at one)."""
    return float(np.linalg.cond(jacobian(q, flange_to_tool)[0]))


def within_limits(q, margin: float = 0.0) -> np.ndarray:
    """Which joints are inside their limits shrunk by ``margin`` (rad), shape (6,) bool."""
    q = check_joints(q)
    return (q >= JOINT_LOWER + margin) & (q <= JOINT_UPPER - margin)


def describe_limit(i: int) -> str:
    """Joint ``i``'s (0-based) limits in words: ``"-45 to 225 deg"``."""
    return f"{np.degrees(JOINT_LOWER[i]):.0f} to {np.degrees(JOINT_UPPER[i]):.0f} deg"


def inverse_kinematics(target, q_seed, flange_to_tool=None, iterations: int = 200,
                       tolerance: float = 1e-6, damping: float = 1e-3):
    """Joint positions that put the tool at ``target``, found from ``q_seed``.

    Damped least squares on the geometric Jacobian, each step limited to 0.2 rad, towards
    the rotation by the shortest way: it follows the branch the seed is on and turns the
    way a resolved-rate motion from the seed would, so it answers "where would the joints
    be", not "is there any solution".

    Parameters
    ----------
    target : array-like, shape (4, 4)
        The tool frame wanted, in ``base`` (m).
    q_seed : array-like, shape (6,)
        Joint positions to start from (rad).
    flange_to_tool : array-like, shape (4, 4), optional
    iterations : int
    tolerance : float
        On the norm of the pose error (m and rad together).
    damping : float
        The damped least-squares lambda.

    Returns
    -------
    q : numpy.ndarray, shape (6,)
        The joints reached (rad), continuous from the seed (not wrapped: a joint may
        have turned past +-pi on its way, as the robot would).
    converged : bool
        Whether the pose error fell below ``tolerance``; the joint limits are not checked.
    """
    target = np.asarray(target, dtype=float)
    q = check_joints(q_seed).copy()
    for _ in range(iterations):
        jac, tool = jacobian(q, flange_to_tool)
        # The rotation still to make, by the shortest way (the log map), as a pose servo
        # turns: so that the joints found are those a motion to the pose would reach.
        w = sp.rotation_vector(target[:3, :3] @ tool[:3, :3].T)
        error = np.concatenate([target[:3, 3] - tool[:3, 3], w])
        if np.linalg.norm(error) < tolerance:
            return q, True
        step = np.linalg.solve(jac.T @ jac + damping**2 * np.eye(6), jac.T @ error)
        largest = np.abs(step).max()
        q = q + (step * (0.2 / largest) if largest > 0.2 else step)
    return q, False


def limit_margin(q) -> float:
    """The smallest distance of any joint from its limit (rad); negative past one."""
    q = check_joints(q)
    return float(np.min(np.minimum(q - JOINT_LOWER, JOINT_UPPER - q)))
