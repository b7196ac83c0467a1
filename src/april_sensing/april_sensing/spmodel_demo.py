"""``ros2 run april_sensing spmodel_demo``: the SPmodel estimates of Fig. 3 and Fig. 4 on
synthetic readings, against their ground truth.

The frontal sensor mounts and the default noise levels come from the cell file
(april_description/config/cell.yaml).

No robot, simulator or ROS graph is involved: readings are made from a known plane and a
known edge with the robot positioning error and the range noise the model assumes, and
each estimate is printed with its error in standard deviations. It shows what the
sensing server will compute from real readings.
"""

import argparse

import numpy as np

import april_spmodel as sp
from april_description.cell import load_cell

# The cell's frontal sensors: their frames in the tool frame (x along the beam = tool z).
CELL = load_cell()
RF_MOUNT = sp.matrix_to_location(CELL.sensor("rf").mount)
LF_MOUNT = sp.matrix_to_location(CELL.sensor("lf").mount)


def _ray_to_plane(x_sensor, plane):
    origin, beam = x_sensor[:3], sp.angles_to_rotation(x_sensor[3:])[:, 0]
    normal = sp.angles_to_rotation(plane[3:])[:, 2]
    return float((plane[:3] - origin) @ normal / (beam @ normal))


def _read(rng, pose, cov_robot, mount, plane, range_std):
    true_pose = sp.oplus(pose, rng.multivariate_normal(np.zeros(6), cov_robot))
    return _ray_to_plane(sp.oplus(true_pose, mount), plane) + rng.normal(0.0, range_std)


def sense_plane(rng, plane, standoff, cov_robot, range_std):
    """Fig. 3: two frontal pairs, a quarter turn about the tool z between them."""
    pose1 = sp.oplus(plane, [0.0, 0.0, standoff + RF_MOUNT[2], np.pi, 0.0, 0.3])
    frames = []
    for pose in (pose1, sp.oplus(pose1, sp.QUARTER_TURN_Z)):
        points = [sp.sensor_point(np.zeros(6), np.zeros((6, 6)), m,
                                  _read(rng, pose, cov_robot, m, plane, range_std), range_std**2)
                  for m in (RF_MOUNT, LF_MOUNT)]
        pair = sp.frame_from_point_pair(*points[0], *points[1], x_axis_hint=[0, 0, 1])
        frames.append(sp.sensed_frame(pose, cov_robot, *pair))
    outward = sp.angles_to_rotation(pose1[3:])[:, 2] * -1.0
    return sp.plane_from_frames(*frames[0], *frames[1], outward=outward)


def sense_edge(rng, edge, length, standoff, cov_robot, range_std):
    """Fig. 4: a point near each end, where the RF beam crosses the edge (x along the edge,
    z up: the face holding it is the edge frame's xy plane).

    The guarded motion stops where the *true* beam meets the edge; the robot reports that
    pose with its positioning error, so the error shows in the sensed point.
    """
    points = []
    looking_down = [0.0, 0.0, standoff, 0.0, np.pi / 2, 0.0]       # beam (x) along -z
    for along in (0.1 * length, 0.9 * length):
        beam_on_edge = sp.oplus(sp.oplus(edge, [along, 0.0, 0.0, 0.0, 0.0, 0.0]),
                                looking_down)
        true_pose = sp.oplus(beam_on_edge, sp.ominus(RF_MOUNT))
        error = rng.multivariate_normal(np.zeros(6), cov_robot)
        reported = sp.oplus(true_pose, sp.ominus(error))
        d = _ray_to_plane(sp.oplus(true_pose, RF_MOUNT), edge) + rng.normal(0.0, range_std)
        points.append(sp.sensor_point(reported, cov_robot, RF_MOUNT, d, range_std**2))
    return sp.edge_from_points(*points[0], *points[1]), points


def _report(name, x_est, cov, truth, components):
    e = sp.oplus(sp.ominus(x_est), truth)
    labels = ["dpx", "dpy", "dpz", "dpsi", "dtheta", "dphi"]
    print(f"{name}: estimate {np.round(x_est, 4)}")
    for i in components:
        std = np.sqrt(cov[i, i])
        unit, scale = ("mm", 1e3) if i < 3 else ("mrad", 1e3)
        print(f"    {labels[i]:>6}: error {e[i] * scale:+8.3f} {unit}, "
              f"std {std * scale:7.3f} {unit}  ({e[i] / std:+5.2f} sigma)")


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seed", type=int, default=1, help="noise seed")
    std = CELL.positioning_std
    parser.add_argument("--robot-pos-std", type=float, default=float(std[0]),
                        help="m (default: the cell file's)")
    parser.add_argument("--robot-rot-std", type=float, default=float(std[3]),
                        help="rad (default: the cell file's)")
    parser.add_argument("--range-std", type=float, default=None,
                        help="m (default: the RF sensor's noise at the standoff)")
    parser.add_argument("--standoff", type=float, default=0.05, help="m")
    args = parser.parse_args(argv)
    if args.range_std is None:
        args.range_std = float(CELL.sensor("rf").model.nominal_std(args.standoff))
    rng = np.random.default_rng(args.seed)
    cov_robot = np.diag([args.robot_pos_std**2] * 3 + [args.robot_rot_std**2] * 3)
    print("SPmodel on synthetic readings: robot error "
          f"{args.robot_pos_std * 1e3:g} mm / {args.robot_rot_std * 1e3:g} mrad, "
          f"range noise {args.range_std * 1e3:g} mm, standoff {args.standoff * 1e3:g} mm\n")
    top = np.array([0.60, 0.10, 0.12, 0.03, -0.02, 0.5])       # a box's tilted top face
    x_s, cov_s = sense_plane(rng, top, args.standoff, cov_robot, args.range_std)
    truth = np.concatenate([x_s[:3] - ((x_s[:3] - top[:3])
                            @ sp.angles_to_rotation(top[3:])[:, 2])
                            * sp.angles_to_rotation(top[3:])[:, 2], top[3:]])
    _report("plane (Fig. 3), bound components", x_s, cov_s, truth, [2, 3, 4])
    edge = np.array([0.55, -0.05, 0.12, 0.0, 0.0, 0.2])         # a horizontal edge, 15 cm
    (x_e, cov_e), points = sense_edge(rng, edge, 0.15, args.standoff, cov_robot,
                                      args.range_std)
    truth_e = edge.copy()
    foot = edge[:3] + ((x_e[:3] - edge[:3]) @ sp.angles_to_rotation(edge[3:])[:, 0]) \
        * sp.angles_to_rotation(edge[3:])[:, 0]
    truth_e[:3] = foot
    _report("edge (Fig. 4), bound components", x_e, cov_e, truth_e, [1, 2, 5])
    length = sp.edge_length(*points[0], *points[1], whole_edge=False)
    print(f"\nedge length between the sensed points: {length.value * 1e3:.2f} mm "
          f"+- {length.std * 1e3:.2f} mm (a lower bound of the edge's 150 mm)")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
