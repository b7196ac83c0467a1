"""Faults of the cell's processes, the nodes each in a process of its own (benchmarks/
faults.py runs them; the bench's ``faults`` table too).

Per run, a box at a random place and yaw (the run's seed), the simulator, the compliance
controller and the sensing server (and the Recognize server, for a recognition) each
started as a process here, a client node in this process watching /april/robot_status:

``controller_death_run``
    A plane goal on the box top; while its guarded approach moves the robot, the
    controller is killed (SIGKILL). Then a controller is started again and the same goal
    sent: served?
``driver_stall_run``
    The same goal; while the approach moves the robot, the simulator's process is stopped
    (SIGSTOP) for DRIVER_STALL s of wall time and let go on (SIGCONT). The simulator is
    the robot here: stalled, its physics stand still too, so the goal should go on to its
    end (the sensing server's driver_timeout is 2 s). Then the goal again.
``sensing_death_run``
    A Recognize goal on the vision's footprint; while one of its sensing goals moves the
    robot, the sensing server is killed (SIGKILL). Its DDS participant is seen gone only
    after its 20 s lease, so the Recognize server goes by the sensing goal's heartbeat
    (SENSING_SILENCE). Then a sensing server is started again and a recognition of one
    sensing goal sent: served?

Each run's goal is sent once the server is up and the client here hears the robot's
status and the controller's (``ProcessCell.up``): a goal sent before would move the robot
unwatched, its fault put in too late. The client here sends a goal again once if it is
unanswered for CLIENT_RESEND (a server just started may not have matched the first
request), as a robust client does; a run whose client executor failed is reported as one
that measured nothing.

Measured each time: when the robot stopped for good after the fault (its applied twist
under STOPPED_SPEED from that status on; simulated and wall s), how the goal ended (its
status, cause, message), contacts, and whether the next goal was served. Processes
started here are ended here, by their ids.
"""

import os
import signal
import subprocess
import sys
import tempfile
import threading
import time
from pathlib import Path

import numpy as np
import yaml

sys.path.insert(0, str(Path(__file__).resolve().parent))

from april_cli import rosenv  # noqa: E402

rosenv.apply(os.environ)

import rclpy  # noqa: E402
from action_msgs.msg import GoalStatus  # noqa: E402
from rclpy.action import ActionClient  # noqa: E402
from rclpy.context import Context  # noqa: E402
from rclpy.experimental import EventsExecutor  # noqa: E402

import april_spmodel as sp  # noqa: E402
from april_bringup.active import one_object_scene  # noqa: E402
from april_description import names  # noqa: E402
from april_description.config_file import share_file  # noqa: E402
from april_description.models import load_models  # noqa: E402
from april_interfaces.action import Recognize, SenseFeature  # noqa: E402
from april_interfaces.msg import ComplianceStatus, RobotStatus  # noqa: E402
from april_ros.actions import cancel_if_accepted  # noqa: E402
from april_ros.processes import end_processes  # noqa: E402
from april_sensing import observations as ob  # noqa: E402
from april_sensing.conversions import goal_msg  # noqa: E402
from april_sim import scene as scenes  # noqa: E402

DOMAIN = int(os.environ.get("APRIL_BENCH_DOMAIN", "64"))
#: The hypothesis covariance of the good goals: 1 cm and 3 deg.
HYPOTHESIS_COV = np.diag([0.01**2] * 3 + [np.radians(3.0)**2] * 3)
#: How long the statuses of a robot coming to rest are waited for after a goal's end (s of
#: wall time: synchronous steps come LATE_WAIT apart without a controller).
SETTLE_WALL = 2.0
#: How long a good goal may take (s of wall time).
GOAL_TIMEOUT = 120.0
#: How long the driver's process is stopped (s of wall time).
DRIVER_STALL = 0.5
BASE = share_file("april_sim", scenes.__file__, "config", "scenes", "default.yaml")
#: The robot counts as stopped below these speeds of its applied twist (m/s, rad/s): the
#: plant's lag decays a twist towards zero, never to it.
STOPPED_SPEED = (1e-3, 1e-2)
SIM, CONTROLLER, SENSING, RECOGNIZE = ("april_sim.sim_node", "april_control.controller_node",
                                       "april_sensing.sensing_node",
                                       "april_recognition.recognize_server")


def wait_for(future, seconds: float):
    """The future's result, or None after ``seconds`` of wall time (another thread
    spins the executor)."""
    end = time.monotonic() + seconds
    while not future.done() and time.monotonic() < end:
        time.sleep(0.005)
    return future.result() if future.done() else None


class Spinner:
    """An executor spun on a thread, a short wait at a time, until ``stop``."""

    def __init__(self, executor):
        self.executor, self.error = executor, None
        self._stop = threading.Event()
        self.thread = threading.Thread(target=self._spin, daemon=True)
        self.thread.start()

    def _spin(self):
        try:
            while not self._stop.is_set():
                self.executor.spin_once(timeout_sec=0.05)
        except Exception as error:  # noqa: BLE001  (the campaign reports it)
            self.error = error

    def stop(self):
        """Stop spinning, join the thread, shut the executor down; the spin's error."""
        self._stop.set()
        self.thread.join(10.0)
        self.executor.shutdown()
        return self.error


def node_process(module: str, env: dict, *parameters: str) -> subprocess.Popen:
    """``python -m module`` (a node's main) with ``parameters`` (``name:=value``)."""
    args = [sys.executable, "-m", module, "--ros-args"]
    for p in parameters:
        args += ["-p", p]
    return subprocess.Popen(args, env=env, stdout=subprocess.DEVNULL,
                            stderr=subprocess.DEVNULL)


def stopped(msg: RobotStatus) -> bool:
    a = msg.applied
    return (np.linalg.norm([a.linear.x, a.linear.y, a.linear.z]) < STOPPED_SPEED[0]
            and np.linalg.norm([a.angular.x, a.angular.y, a.angular.z]) < STOPPED_SPEED[1])


def stamp_of(msg) -> float:
    return msg.header.stamp.sec + msg.header.stamp.nanosec * 1e-9


class Watch:
    """The robot's status, and when the controller's statuses came, as this process's
    node sees them."""

    def __init__(self, node):
        self.statuses = []
        self.compliance = []
        self.lock = threading.Lock()
        node.create_subscription(RobotStatus, names.ROBOT_STATUS, self._take, 100)
        node.create_subscription(ComplianceStatus, names.COMPLIANCE_STATUS,
                                 lambda _m: self.compliance.append(time.monotonic()), 100)

    def compliance_since(self, wall: float) -> bool:
        """Whether a compliance status came after ``wall`` (wall s)."""
        return bool(self.compliance) and self.compliance[-1] > wall

    def _take(self, msg):
        with self.lock:
            self.statuses.append((time.monotonic(), msg))

    def since(self, wall: float) -> list:
        with self.lock:
            return [(t, m) for t, m in self.statuses if t >= wall]

    def moving(self) -> bool:
        recent = self.since(0.0)[-1:]
        return bool(recent) and not stopped(recent[0][1])

    def contacts(self) -> int:
        return max((m.contacts for _, m in self.since(0.0)), default=0)

    def stop_after(self, wall: float) -> dict:
        """When the robot stopped for good after ``wall`` (wall s): the first status from
        which on every status is stopped; simulated and wall s after the last status
        before ``wall`` (None: it did not)."""
        before = [m for t, m in self.since(0.0) if t < wall]
        after = self.since(wall)
        moving = [k for k, (_, m) in enumerate(after) if not stopped(m)]
        first = 0 if not moving else moving[-1] + 1
        stop = after[first] if first < len(after) and before else None
        return {"stop_sim_s": None if stop is None else stamp_of(stop[1]) - stamp_of(before[-1]),
                "stop_wall_s": None if stop is None else stop[0] - wall}


class ProcessCell:
    """The cell's nodes ``modules`` each in a process (domain ``domain``; the scene of one
    box at seed's place), and a client node here with a Watch and the action clients."""

    def __init__(self, seed: int, domain: int, modules):
        self.seed, self.domain, self.modules = seed, domain, tuple(modules)
        self.processes = {}

    def __enter__(self):
        self.folder = tempfile.TemporaryDirectory(prefix="april-fault-")
        library = load_models()
        data = one_object_scene(BASE, self.seed, models=("box",))
        self.scene_file = Path(self.folder.name) / "scene.yaml"
        self.scene_file.write_text(yaml.safe_dump(data))
        scene = scenes.load_scene(library, self.scene_file)
        truth = scenes.true_face(scene, library, scene.objects[0].name, "face_1")
        self.plane_goal = goal_msg(sp.PLANE, scenes.perturbed(
            truth, 0.01, np.radians(3.0), np.random.default_rng(self.seed)), HYPOTHESIS_COV)
        self.env = dict(os.environ, ROS_DOMAIN_ID=str(self.domain))
        self.context = Context()
        rclpy.init(context=self.context, domain_id=self.domain)
        self.spinner = self.node = None
        try:
            for module in self.modules:
                self.start(module)
            self.node = rclpy.create_node("april_fault_probe", context=self.context)
            # Everything the node holds made before it spins: the EventsExecutor spinning
            # on another thread blocks a node that makes a subscription meanwhile.
            self.watch = Watch(self.node)
            self.sense = ActionClient(self.node, SenseFeature, names.SENSE_FEATURE)
            self.recognize = ActionClient(self.node, Recognize, names.RECOGNIZE)
            executor = EventsExecutor(context=self.context)
            executor.add_node(self.node)
            self.spinner = Spinner(executor)
        except BaseException:
            self.__exit__(None, None, None)       # the processes started, ended
            raise
        return self

    def up(self, client, what: str, seconds: float = 60.0) -> str:
        """Wait until ``client``'s server is up and this node hears the robot's status and
        the controller's: "" then, else what was not up (a goal sent before the status is
        heard would move the robot unwatched, its fault put in too late)."""
        end = time.monotonic() + seconds
        if not client.wait_for_server(timeout_sec=seconds):
            return f"no {what} in {seconds:g} s"
        while not (self.watch.since(0.0) and self.watch.compliance):
            if time.monotonic() > end:
                return (f"no robot status (heard {len(self.watch.since(0.0))}) or "
                        f"compliance status (heard {len(self.watch.compliance)}) in "
                        f"{seconds:g} s")
            time.sleep(0.05)
        return ""

    def start(self, module: str) -> subprocess.Popen:
        parameters = ((f"scene_file:={self.scene_file}", "publish_ground_truth:=false")
                      if module == SIM else ("use_sim_time:=true",))
        self.processes[module] = node_process(module, self.env, *parameters)
        return self.processes[module]

    def kill(self, module: str) -> None:
        process = self.processes.pop(module)
        os.kill(process.pid, signal.SIGKILL)
        process.wait()

    def __exit__(self, *exc):
        if self.spinner is not None:
            self.spinner.stop()
        if self.node is not None:
            self.node.destroy_node()
        rclpy.try_shutdown(context=self.context)
        end_processes(list(self.processes.values()), 10.0)
        self.folder.cleanup()
        return False


def _until_moving(cell: ProcessCell, result, phases: list, phase: str) -> str:
    """Wait until the last feedback is ``phase`` and the robot moves; "" then, else what
    went otherwise."""
    end = time.monotonic() + GOAL_TIMEOUT
    while time.monotonic() < end and not result.done():
        if phases and phases[-1] == phase and cell.watch.moving():
            return ""
        time.sleep(0.005)
    if result.done():
        heard = [a for a, b in zip(phases, [None, *phases], strict=False) if a != b]
        seen = [m for _, m in cell.watch.since(0.0)]
        return (f"the goal ended before the fault: {result.result().result.message} (phases "
                f"heard {heard}; {len(seen)} robot statuses, "
                f"{sum(not stopped(m) for m in seen)} of them moving)")
    return f"the robot never moved in {GOAL_TIMEOUT:g} s (phases {sorted(set(phases))})"


#: This client's goal unanswered for this long (s of wall time) is sent again, as a robust
#: client does: a server just started may not have matched the first request yet.
CLIENT_RESEND = 10.0


def _sent(client, goal, phases: list):
    """The goal's handle once accepted (None: refused, or no answer to two sendings)."""
    for _ in range(2):
        sending = client.send_goal_async(goal, feedback_callback=lambda f: phases.append(
            f.feedback.phase))
        sent = wait_for(sending, CLIENT_RESEND)
        if sent is not None:
            return sent if sent.accepted else None
        sending.add_done_callback(cancel_if_accepted)
    return None


def _probe_failed(cell, out: dict) -> dict:
    """The row, or an error row when this process's executor failed meanwhile (the run
    measured nothing of the cell)."""
    error = cell.spinner.error if cell.spinner is not None else None
    if error is None and cell.spinner is not None and cell.spinner.thread.is_alive():
        return out
    return {"seed": out["seed"], "error": f"the probe's executor failed: {error!r}"}


def _moving_goal(cell: ProcessCell, client, goal, phase: str) -> tuple:
    """Send ``goal`` on ``client`` and wait until its feedback says ``phase`` with the
    robot moving: ``(its result future, "")``, or ``(None, what went otherwise)``."""
    phases = []
    sent = _sent(client, goal, phases)
    if sent is None:
        return None, "the goal was not accepted"
    result = sent.get_result_async()
    why = _until_moving(cell, result, phases, phase)
    return (None, why) if why else (result, "")


def _ended(answer) -> dict:
    return {"status": None if answer is None else int(answer.status),
            "cause": None if answer is None else getattr(answer.result, "cause", None),
            "message": None if answer is None else answer.result.message}


def _sensing_fault_run(seed: int, domain: int, fault) -> dict:
    """A plane goal on the box top; ``fault(cell)`` while its guarded approach moves the
    robot, which returns the module to start again ("" for none); then the goal again."""
    out = {"seed": seed}
    with ProcessCell(seed, domain, (SIM, CONTROLLER, SENSING)) as cell:
        why = cell.up(cell.sense, "sensing server")
        if why:
            return {**out, "error": why}
        result, why = _moving_goal(cell, cell.sense, cell.plane_goal, "approach")
        if why:
            return {**out, "error": why}
        before = cell.watch.since(0.0)[-1][1]
        out["speed_at_fault"] = float(np.linalg.norm([before.applied.linear.x,
                                                      before.applied.linear.y,
                                                      before.applied.linear.z]))
        at = time.monotonic()
        again = fault(cell)
        answer = wait_for(result, GOAL_TIMEOUT)
        time.sleep(SETTLE_WALL)                 # the statuses of the robot coming to rest
        out.update(cell.watch.stop_after(at), **_ended(answer))
        if again:                               # the node back (its first status seen)
            back = time.monotonic()
            cell.start(again)
            while not cell.watch.compliance_since(back) and time.monotonic() < back + 60.0:
                time.sleep(0.05)
        sent = _sent(cell.sense, cell.plane_goal, [])
        served = None if sent is None else wait_for(sent.get_result_async(), GOAL_TIMEOUT)
        out["next_goal"] = bool(served is not None
                                and served.status == GoalStatus.STATUS_SUCCEEDED)
        out["next_message"] = None if served is None else served.result.message
        out["contacts"] = cell.watch.contacts()
        return _probe_failed(cell, out)


def controller_death_run(seed: int, domain: int) -> dict:
    """The controller killed mid-approach (see the module's docstring)."""
    def kill(cell):
        cell.kill(CONTROLLER)
        return CONTROLLER
    return _sensing_fault_run(seed, domain, kill)


def driver_stall_run(seed: int, domain: int) -> dict:
    """The simulator's process stopped DRIVER_STALL s mid-approach, then let go on; also
    the longest wall gap between two robot statuses around it, and the simulated time
    between them (the robot's motion while the driver stood still)."""
    gap = {}

    def stall(cell):
        pid = cell.processes[SIM].pid
        at = time.monotonic()
        os.kill(pid, signal.SIGSTOP)
        time.sleep(DRIVER_STALL)
        os.kill(pid, signal.SIGCONT)
        time.sleep(DRIVER_STALL)
        seen = cell.watch.since(at - 0.2)
        pairs = [(b[0] - a[0], stamp_of(b[1]) - stamp_of(a[1]))
                 for a, b in zip(seen, seen[1:], strict=False)]
        wall, sim = max(pairs, default=(None, None))
        gap.update(stall_wall_gap_s=wall, stall_sim_s=sim)
        return ""
    return {**_sensing_fault_run(seed, domain, stall), **gap}


def sensing_death_run(seed: int, domain: int) -> dict:
    """The sensing server killed while a recognition's sensing goal moves the robot."""
    out = {"seed": seed}
    with ProcessCell(seed, domain, (SIM, CONTROLLER, SENSING, RECOGNIZE)) as cell:
        why = cell.up(cell.recognize, "Recognize server")
        if why:
            return {**out, "error": why}
        result, why = _moving_goal(cell, cell.recognize, Recognize.Goal(), "sensing")
        if why:
            return {**out, "error": why}
        at = time.monotonic()
        cell.kill(SENSING)
        answer = wait_for(result, GOAL_TIMEOUT)
        out["abort_wall_s"] = time.monotonic() - at if answer is not None else None
        time.sleep(SETTLE_WALL)
        out.update(cell.watch.stop_after(at), **_ended(answer))
        cell.start(SENSING)
        if not cell.sense.wait_for_server(timeout_sec=60.0):
            return {**out, "next_goal": False, "next_message": "no sensing server back"}
        sent = _sent(cell.recognize, Recognize.Goal(feature_budget=1), [])
        served = None if sent is None else wait_for(sent.get_result_async(), GOAL_TIMEOUT)
        # Served: one sensing goal ran to its end (whatever the recognition made of it).
        out["next_goal"] = bool(served is not None and served.result.goals == 1)
        out["next_message"] = None if served is None else served.result.message
        out["contacts"] = cell.watch.contacts()
        return _probe_failed(cell, out)


def campaign(run, runs: int, seed: int, domain: int = DOMAIN) -> dict:
    """``runs`` of ``run`` from seed ``seed`` on, each in its own domain (``domain`` +
    run): the rows and their tallies."""
    rows = [run(seed + k, domain + k) for k in range(runs)]
    done = [r for r in rows if "error" not in r]
    stops = [r["stop_sim_s"] for r in done if r["stop_sim_s"] is not None]
    return {"runs": runs, "rows": rows, "errors": len(rows) - len(done),
            "stopped": len(stops),
            "stop_sim_s_max": max(stops) if stops else None,
            "stop_wall_s_max": max((r["stop_wall_s"] for r in done
                                    if r["stop_wall_s"] is not None), default=None),
            "succeeded": sum(r["status"] == GoalStatus.STATUS_SUCCEEDED for r in done),
            "next_goal_served": sum(bool(r.get("next_goal")) for r in done),
            "contacts": sum(r.get("contacts", 0) for r in done)}


def controller_death(runs: int, seed: int, domain: int = DOMAIN) -> dict:
    out = campaign(controller_death_run, runs, seed, domain)
    out["aborted_naming_the_controller"] = sum(
        r["status"] == GoalStatus.STATUS_ABORTED
        and r["cause"] in (ob.CONTROLLER_SILENT, ob.ROBOT_STOPPED)
        and "controller" in (r["message"] or "") for r in out["rows"] if "error" not in r)
    return out


def driver_stall(runs: int, seed: int, domain: int = DOMAIN) -> dict:
    return campaign(driver_stall_run, runs, seed, domain)


def sensing_death(runs: int, seed: int, domain: int = DOMAIN) -> dict:
    out = campaign(sensing_death_run, runs, seed, domain)
    done = [r for r in out["rows"] if "error" not in r]
    out["aborted_naming_the_sensing_server"] = sum(
        r["status"] == GoalStatus.STATUS_ABORTED
        and (r["message"] or "").startswith("sensing server silent") for r in done)
    out["abort_wall_s_max"] = max((r["abort_wall_s"] for r in done
                                   if r["abort_wall_s"] is not None), default=None)
    return out
