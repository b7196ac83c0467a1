"""Range-to-correction latency of the compliance controller, and the highest control rate
it holds without a missed sample, for each rclpy executor.

    python benchmarks/control_latency.py latency [--samples 2000]
    python benchmarks/control_latency.py rate [--seconds 60] [--rates 100 200 500 1000]

A stand-in driver publishes the six ranges of one sample (one stamp) and waits for the
correction stamped with it. ``latency``: the round trip from the first range published to
the correction received, in one process (driver and controller on one executor of the kind
tried) and across processes (the controller run as `compliance_controller --executor X`,
the driver on a SingleThreadedExecutor); median and p99. The EventsExecutor (rclpy 7.1.6)
does not answer services, so it is tried in one process only. ``rate``: the driver publishes a
sample every 1/rate s of wall time for the given time; a sample whose correction has not
come when the next is due is missed. The highest rate with no miss is reported.

Each configuration runs on a ROS_DOMAIN_ID of its own, discovery on localhost.
"""

import argparse
import os
import subprocess
import sys
import threading
import time

import numpy as np
import rclpy
from geometry_msgs.msg import TwistStamped
from rclpy.context import Context
from rclpy.node import Node
from sensor_msgs.msg import Range

from april_cli import rosenv
from april_control import compliance as law
from april_control.controller_node import ComplianceControllerNode
from april_description import names
from april_description.cell import SENSOR_NAMES
from april_ros import messages
from april_ros.run_node import EXECUTORS

DOMAIN = int(os.environ.get("APRIL_BENCH_DOMAIN", "61"))
#: (separate process, executor). The EventsExecutor of rclpy 7.1.6 does not answer
#: services (SetCompliance), so a controller process on it cannot be configured: it is
#: measured in one process only, configured directly.
CONFIGURATIONS = ((False, "single"), (False, "multi"), (False, "events"), (True, "single"),
                  (True, "multi"))


class Driver:
    """Publishes samples and times the corrections that answer them."""

    def __init__(self, node: Node):
        self.node = node
        self.pubs = [node.create_publisher(Range, names.range_topic(s), 10)
                     for s in SENSOR_NAMES]
        self.answered = {}
        self.sent = {}
        self.lock = threading.Lock()
        self.arrived = threading.Condition(self.lock)
        node.create_subscription(TwistStamped, names.TWIST_CORRECTION, self._on_correction, 10)

    def _on_correction(self, msg):
        key = messages.nanoseconds(msg.header.stamp)
        with self.lock:
            self.answered[key] = time.perf_counter()
            self.arrived.notify_all()

    def send(self, k: int) -> int:
        """Publish sample ``k``, stamped now (so that it is never stale); its stamp (ns)."""
        stamp_ns = time.time_ns() // 1000 * 1000 + k % 1000
        msg = Range(radiation_type=Range.INFRARED, min_range=0.02, max_range=0.3, range=0.05)
        msg.header.stamp = messages.time_from_nanoseconds(stamp_ns)
        with self.lock:
            self.sent[stamp_ns] = time.perf_counter()
        for name, pub in zip(SENSOR_NAMES, self.pubs, strict=True):
            msg.header.frame_id = names.sensor_frame(name)
            pub.publish(msg)
        return stamp_ns

    def done(self, stamp_ns: int) -> bool:
        with self.lock:
            return stamp_ns in self.answered

    def wait(self, stamp_ns: int, timeout: float) -> bool:
        """Block (without holding the GIL in a busy loop) until the correction came."""
        with self.arrived:
            return self.arrived.wait_for(lambda: stamp_ns in self.answered, timeout)

    def latencies(self) -> np.ndarray:
        with self.lock:
            return np.array([self.answered[k] - self.sent[k] for k in self.sent
                             if k in self.answered])


def _configure(controller: ComplianceControllerNode) -> None:
    controller.configure(law.make_config(True, ["rf", "lf"], law.frontal_gain(-5.0, -100.0)
                                         .ravel(), [0.05, 0.05], controller.ranges))


class Setup:
    """A driver, and a controller in this process or another, on one domain."""

    def __init__(self, executor: str, separate: bool, domain: int):
        env = dict(os.environ)
        rosenv.apply(env)
        env["ROS_DOMAIN_ID"] = str(domain)
        self.context = Context()
        rclpy.init(context=self.context, domain_id=domain)
        self.process = None
        driver_node = Node("bench_driver", context=self.context)
        self.driver = Driver(driver_node)
        if separate:
            self.spinner = EXECUTORS["single"](context=self.context)
            self.process = subprocess.Popen(
                [sys.executable, "-m", "april_control.controller_node", "--executor", executor],
                env=env, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
            self.controller = None
        else:
            self.spinner = EXECUTORS[executor](context=self.context)
            self.controller = ComplianceControllerNode(context=self.context)
            _configure(self.controller)
            self.spinner.add_node(self.controller)
        self.spinner.add_node(driver_node)
        self.stop = threading.Event()
        self.thread = threading.Thread(target=self._spin, daemon=True)
        self.thread.start()
        deadline = time.monotonic() + 20
        while driver_node.count_subscribers(names.range_topic("rf")) == 0 or \
                driver_node.count_publishers(names.TWIST_CORRECTION) == 0:
            if time.monotonic() > deadline:
                raise RuntimeError("the controller did not come up")
            time.sleep(0.05)
        if separate:
            self._configure_remote(driver_node)
        time.sleep(0.5)

    def _configure_remote(self, node: Node) -> None:
        from april_interfaces.srv import SetCompliance

        client = node.create_client(SetCompliance, names.SET_COMPLIANCE)
        if not client.wait_for_service(timeout_sec=20):
            raise RuntimeError("no SetCompliance service")
        request = SetCompliance.Request(enable=True, sensors=["rf", "lf"],
                                        gain_matrix=law.frontal_gain(-5.0, -100.0).ravel()
                                        .tolist(), setpoints=[0.05, 0.05])
        future = client.call_async(request)
        deadline = time.monotonic() + 20
        while not future.done():
            if time.monotonic() > deadline:
                raise RuntimeError("SetCompliance did not answer")
            time.sleep(0.01)

    def _spin(self):
        while not self.stop.is_set() and self.context.ok():
            self.spinner.spin_once(timeout_sec=0.05)

    def close(self):
        self.stop.set()
        self.thread.join(5)
        if self.process is not None:
            self.process.terminate()
            self.process.wait(10)
        self.spinner.shutdown()
        self.context.try_shutdown()


def latency(samples: int) -> None:
    print("Range -> correction round trip (ms): median, p99, samples answered")
    domain = DOMAIN
    for separate, executor in CONFIGURATIONS:
        setup = Setup(executor, separate, domain)
        domain += 1
        try:
            for k in range(samples):
                setup.driver.wait(setup.driver.send(k), 1.0)
            lat = setup.driver.latencies() * 1e3
        finally:
            setup.close()
        where = "two processes" if separate else "one process  "
        print(f"  {where} {executor:<7} median {np.median(lat):6.3f}  "
              f"p99 {np.percentile(lat, 99):7.3f}  {len(lat)}/{samples}")


def rate(seconds: float, rates: list) -> None:
    print(f"Highest rate held for {seconds:g} s without a missed sample")
    domain = DOMAIN + 10
    for separate, executor in CONFIGURATIONS:
        if executor == "multi":   # its latency (see `latency`) already misses at 50 Hz
            continue
        held = None
        where = "two processes" if separate else "one process"
        for hz in rates:
            setup = Setup(executor, separate, domain)
            domain += 1
            missed, total = 0, 0
            try:
                period = 1.0 / hz
                start = time.perf_counter()
                previous = None
                while time.perf_counter() - start < seconds:
                    due = start + total * period
                    if previous is not None and not setup.driver.wait(
                            previous, max(0.0, due - time.perf_counter())):
                        missed += 1
                    time.sleep(max(0.0, due - time.perf_counter()))
                    previous = setup.driver.send(total)
                    total += 1
            finally:
                setup.close()
            print(f"  {where:<13} {executor:<7} {hz:5d} Hz: {missed} missed of {total}",
                  flush=True)
            if missed:
                break
            held = hz
        print(f"  -> {executor}, {where}: {held} Hz held", flush=True)


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    sub = parser.add_subparsers(dest="what", required=True)
    lat = sub.add_parser("latency")
    lat.add_argument("--samples", type=int, default=2000)
    hold = sub.add_parser("rate")
    hold.add_argument("--seconds", type=float, default=60.0)
    hold.add_argument("--rates", type=int, nargs="+", default=[50, 100, 200, 500, 1000])
    args = parser.parse_args()
    rosenv.apply(os.environ)
    if args.what == "latency":
        latency(args.samples)
    else:
        rate(args.seconds, args.rates)


if __name__ == "__main__":
    main()
