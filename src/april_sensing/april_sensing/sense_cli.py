"""``ros2 run april_sensing sense plane|edge|vertex X Y Z ...``: one SenseFeature goal from
the command line, its feedback (a line as each motion starts), and the result.

The hypothesis frame is built from the arguments (world frame, m): origin ``X Y Z``, z
along ``--normal`` (the face's outward normal, default up), x along ``--direction``
(made orthogonal to the normal; default world x), y = z cross x. For an edge, the origin
is one end, the direction points along the edge to the other end and the face is on the
y side (left of the direction, seen from outside); for a vertex the face is between x and
y. See april_sensing.strategies for the conventions.

Exit status: 0 when the feature was sensed, 1 when the goal was rejected, aborted or
canceled (the message says why), 2 for bad arguments.
"""

import argparse
import signal
import sys
import time

import numpy as np
import rclpy
from action_msgs.msg import GoalStatus
from rclpy.action import ActionClient
from rclpy.signals import SignalHandlerOptions

import april_spmodel as sp
from april_description import names
from april_interfaces.action import SenseFeature
from april_ros import messages
from april_ros.messages import feature_from_msg
from april_sensing.conversions import goal_msg

#: The feature kinds by the names the command line takes.
KIND_BY_NAME = {name: kind for kind, name in sp.KIND_NAMES.items()}
STATUS = {GoalStatus.STATUS_SUCCEEDED: "SUCCEEDED", GoalStatus.STATUS_ABORTED: "ABORTED",
          GoalStatus.STATUS_CANCELED: "CANCELED"}
LABELS = ("dpx", "dpy", "dpz", "dpsi", "dtheta", "dphi")


def hypothesis_frame(origin, normal, direction) -> np.ndarray:
    """The hypothesis location vector (6,) from an origin, a normal and a direction."""
    z = np.asarray(normal, dtype=float)
    if not np.all(np.isfinite(z)) or np.linalg.norm(z) < 1e-9:
        raise ValueError(f"--normal {list(normal)} is not a direction")
    z = z / np.linalg.norm(z)
    d = np.asarray(direction, dtype=float)
    x = d - (d @ z) * z
    if not np.all(np.isfinite(x)) or np.linalg.norm(x) < 1e-6:
        raise ValueError(f"--direction {list(direction)} is along the normal or not finite")
    x /= np.linalg.norm(x)
    return np.concatenate([np.asarray(origin, dtype=float),
                           sp.rotation_to_angles(np.column_stack([x, np.cross(z, x), z]))])


def make_goal(args) -> SenseFeature.Goal:
    x = hypothesis_frame((args.x, args.y, args.z), args.normal, args.direction)
    std = np.array([args.position_std] * 3 + [args.angle_std] * 3)
    return goal_msg(KIND_BY_NAME[args.kind], x, np.diag(std**2), args.length, args.standoff,
                    args.speed, args.timeout, opening=args.opening, width=args.width)


def parse(argv):
    parser = argparse.ArgumentParser(prog="sense", description=__doc__.splitlines()[0])
    parser.add_argument("kind", choices=tuple(KIND_BY_NAME), help="the feature to sense")
    # Three positionals, not one of nargs=3: argparse cannot print a positional's help
    # with a tuple metavar.
    for axis in "xyz":
        parser.add_argument(axis, type=float, help=f"hypothesis origin's {axis} in world (m)")
    parser.add_argument("--normal", nargs=3, type=float, default=(0.0, 0.0, 1.0),
                        metavar=("NX", "NY", "NZ"), help="face outward normal (default up)")
    parser.add_argument("--direction", nargs=3, type=float, default=(1.0, 0.0, 0.0),
                        metavar=("DX", "DY", "DZ"),
                        help="frame x: along the edge (default world x)")
    parser.add_argument("--length", type=float, default=0.0,
                        help="edge length, or a plane's region side (m; 0: the server's)")
    parser.add_argument("--width", type=float, default=0.0,
                        help="an edge's face across it (m; 0: unknown)")
    parser.add_argument("--opening", type=float, default=0.0,
                        help="the gripper's opening (m; 0: the largest the face allows)")
    parser.add_argument("--standoff", type=float, default=0.05, help="m (default 0.05)")
    parser.add_argument("--speed", type=float, default=0.0, help="m/s (0: the server's)")
    parser.add_argument("--timeout", type=float, default=0.0, help="s (0: the server's)")
    parser.add_argument("--position-std", type=float, default=0.01,
                        help="hypothesis position std (m, default 0.01)")
    parser.add_argument("--angle-std", type=float, default=0.05,
                        help="hypothesis angle std (rad, default 0.05)")
    parser.add_argument("--server-timeout", type=float, default=10.0,
                        help="how long to wait for the server (s)")
    return parser.parse_args(argv)


def print_result(result, status: int) -> None:
    print(f"status: {STATUS.get(status, status)}")
    print(f"message: {result.message}")
    print(f"motions: {', '.join(result.motions) or '(none)'}")
    print(f"duration: {messages.seconds(result.duration):.2f} s")
    f = result.feature
    if f.header.frame_id:
        kind, x, cov = feature_from_msg(f)
        print(f"feature {f.id}: {sp.KIND_NAMES[kind]} in {f.header.frame_id}")
        print(f"  position: {np.round(x[:3], 5).tolist()} m")
        r = sp.angles_to_rotation(x[3:])
        axis = r[:, 0] if kind == sp.EDGE else r[:, 2]
        if kind != sp.VERTEX:
            print(f"  {'direction' if kind == sp.EDGE else 'normal'}: "
                  f"{np.round(axis, 5).tolist()}")
        for i in sp.BOUND_COMPONENTS[kind]:
            unit, scale = ("mm", 1e3) if i < 3 else ("mrad", 1e3)
            print(f"  std {LABELS[i]}: {np.sqrt(cov[i, i]) * scale:.3f} {unit}")


def main(argv=None) -> int:
    argv = sys.argv if argv is None else argv
    args = parse(rclpy.utilities.remove_ros_args(argv)[1:])
    try:
        goal = make_goal(args)
    except ValueError as error:
        print(f"sense: error: {error}", file=sys.stderr)
        return 2
    rclpy.init(args=argv, signal_handler_options=SignalHandlerOptions.NO)
    node = rclpy.create_node("april_sense")
    interrupted = []
    signal.signal(signal.SIGINT, lambda *_: interrupted.append(True))
    signal.signal(signal.SIGTERM, lambda *_: interrupted.append(True))
    try:
        return _run(node, goal, args, interrupted)
    finally:
        node.destroy_node()
        rclpy.try_shutdown()


def _spin_until(node, future, timeout: float, interrupted) -> bool:
    end = time.monotonic() + timeout
    while not future.done() and not interrupted and time.monotonic() < end:
        rclpy.spin_once(node, timeout_sec=0.05)
    return future.done()


def _run(node, goal, args, interrupted) -> int:
    client = ActionClient(node, SenseFeature, names.SENSE_FEATURE)
    if not client.wait_for_server(timeout_sec=args.server_timeout):
        print(f"sense: error: no action server {names.SENSE_FEATURE} within "
              f"{args.server_timeout:g} s", file=sys.stderr)
        return 1

    shown = []

    def on_feedback(msg):             # one line per motion: when it starts
        fb = msg.feedback
        if shown and shown[-1] == (fb.motion_index, fb.phase):
            return
        shown.append((fb.motion_index, fb.phase))
        ranges = " ".join(f"{name} {r:.4f} m"
                          for name, r in zip(fb.ranges.sensors[:2], fb.ranges.range[:2],
                                             strict=False))
        print(f"feedback: motion {fb.motion_index} ({fb.phase}); {ranges}", flush=True)

    sent = client.send_goal_async(goal, feedback_callback=on_feedback)
    if not _spin_until(node, sent, args.server_timeout, interrupted):
        print("sense: error: the server did not answer the goal", file=sys.stderr)
        return 1
    handle = sent.result()
    if not handle.accepted:
        print("status: REJECTED (the server runs one goal at a time; see its log)")
        return 1
    print(f"goal accepted: {sp.KIND_NAMES[goal.kind]}", flush=True)
    result = handle.get_result_async()
    while not _spin_until(node, result, 3600.0, interrupted):
        if interrupted:
            print("canceling...", flush=True)
            cancel = handle.cancel_goal_async()
            interrupted.clear()
            _spin_until(node, cancel, 5.0, interrupted)
            _spin_until(node, result, 10.0, interrupted)
            break
    if not result.done():
        print("sense: error: no result", file=sys.stderr)
        return 1
    answer = result.result()
    print_result(answer.result, answer.status)
    return 0 if answer.status == GoalStatus.STATUS_SUCCEEDED else 1


if __name__ == "__main__":
    sys.exit(main())
