"""Wall time and simulated time per sensed plane and edge, over ROS, as a user runs it.

    python benchmarks/sensing_timing.py [--mode lockstep|synchronous] [--repeats 3]

Starts the simulator (in the given time mode), the compliance controller and the sensing
server as three processes (``april run``, loopback only, domain 88 unless ROS_DOMAIN_ID
is set), then sends SenseFeature goals for the default scene's box top (PLANE) and its -y
top edge (EDGE), alternately, from hypotheses 1 cm and 3 deg off, and prints per goal the
wall time from sending to the result, the simulated time the result reports, their ratio
and the outcome. Ends the three processes it started, by their ids.
"""

import argparse
import os
import subprocess
import sys
import time

import numpy as np
import rclpy
from action_msgs.msg import GoalStatus
from rclpy.action import ActionClient

import april_spmodel as sp
from april_description import names
from april_description.models import load_models
from april_interfaces.action import SenseFeature
from april_ros import messages
from april_sensing.conversions import goal_msg
from april_sim import scene as scenes
from april_sim.scene import load_scene


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--mode", choices=("lockstep", "synchronous"), default="lockstep")
    parser.add_argument("--repeats", type=int, default=3)
    args = parser.parse_args()
    env = dict(os.environ, ROS_AUTOMATIC_DISCOVERY_RANGE="LOCALHOST",
               ROS_DOMAIN_ID=os.environ.get("ROS_DOMAIN_ID", "88"))
    os.environ.update(env)
    run = ["april", "run"]
    quiet = ["--ros-args", "--log-level", "warn"]
    procs = [subprocess.Popen([*run, "april_sim", "cell_sim", *quiet, "-p",
                               f"time_mode:={args.mode}"], env=env),
             subprocess.Popen([*run, "april_control", "compliance_controller", *quiet, "-p",
                               "use_sim_time:=true"], env=env),
             subprocess.Popen([*run, "april_sensing", "sensing_server", *quiet, "-p",
                               "use_sim_time:=true"], env=env)]
    library = load_models()
    scene = load_scene(library)
    rng = np.random.default_rng(7)
    features = [("plane", sp.PLANE, scenes.true_face(scene, library, "box_1", "face_1"), 0.0),
                ("edge", sp.EDGE, scenes.true_edge(scene, library, "box_1", 4, 5, "face_1"),
                 0.16)]
    rclpy.init()
    node = rclpy.create_node("april_sensing_timing")
    rows = []
    try:
        client = ActionClient(node, SenseFeature, names.SENSE_FEATURE)
        if not client.wait_for_server(timeout_sec=30.0):
            print("no sensing server", file=sys.stderr)
            return 1
        time.sleep(2.0)                     # let the controller and the simulator connect
        for _ in range(args.repeats):
            for name, kind, truth, length in features:
                hypothesis = scenes.perturbed(truth, 0.01, np.radians(3.0), rng)
                goal = goal_msg(kind, hypothesis, np.diag([1e-4] * 3 + [np.radians(3)**2] * 3),
                                length)
                start = time.perf_counter()
                sent = client.send_goal_async(goal)
                rclpy.spin_until_future_complete(node, sent, timeout_sec=30.0)
                result = sent.result().get_result_async()
                rclpy.spin_until_future_complete(node, result, timeout_sec=600.0)
                wall = time.perf_counter() - start
                answer = result.result()
                simulated = messages.seconds(answer.result.duration)
                ok = answer.status == GoalStatus.STATUS_SUCCEEDED
                rows.append((name, wall, simulated, ok))
                print(f"{args.mode:11s} {name:5s} wall {wall:6.2f} s  sim {simulated:6.2f} s  "
                      f"real-time factor {simulated / wall:4.2f}  "
                      f"{'ok' if ok else answer.result.message}", flush=True)
    finally:
        node.destroy_node()
        rclpy.try_shutdown()
        for p in procs:
            p.terminate()
        for p in procs:
            try:
                p.wait(timeout=10)
            except subprocess.TimeoutExpired:     # ours: end it, and say so
                print(f"process {p.pid} ({' '.join(p.args[2:4])}) ignored SIGTERM for 10 s; "
                      "killed", file=sys.stderr)
                p.kill()
                p.wait()
    for name in ("plane", "edge"):
        mine = [r for r in rows if r[0] == name and r[3]]
        if mine:
            wall, simulated = np.mean([r[1] for r in mine]), np.mean([r[2] for r in mine])
            print(f"mean {name}: wall {wall:.2f} s, sim {simulated:.2f} s "
                  f"({len(mine)} of {args.repeats} succeeded)")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
