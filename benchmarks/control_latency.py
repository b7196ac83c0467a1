"""Range-to-correction latency of the compliance controller, and the highest control rate
it holds without a missed sample, for each rclpy executor.

    python benchmarks/control_latency.py latency [--samples 2000]
    python benchmarks/control_latency.py rate [--seconds 60] [--probe 3]
        [--rates 1000 500 200 100 50] [--executors single events] [--relay]
    python benchmarks/control_latency.py wakeups [--hz 1000] [--seconds 60]

``--relay`` puts a bare relay (RelayNode: a range sample in, a zero twist with its stamp
out) in place of the controller: the floor rclpy itself sets.

A stand-in driver publishes the six ranges of one sample (one april_interfaces/RangeSample
on /april/ranges, as the simulator does) and waits for the correction stamped with it.
``latency``: the round trip from the sample published to the correction received, in one
process (driver and controller on one executor of the kind tried) and across processes
(the controller run as `compliance_controller --executor X`, the driver on the same
executor, or the SingleThreadedExecutor beside a multi-threaded controller); median and
p99. ``rate``: the driver publishes a sample every 1/rate s of wall time for the given
time, on a wall timer of its executor; a sample whose correction has not come within a
period of it is missed. ``search_rate`` finds the highest rate held with no miss, the
search ``make bench`` (benchmarks/bench.py) runs too: each rate, highest first, probed
for ``--probe`` s, the first that passes held for ``--seconds``.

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

from april_cli import rosenv
from april_control import compliance as law
from april_control.controller_node import ComplianceControllerNode
from april_description import names
from april_description.cell import SENSOR_NAMES
from april_interfaces.msg import RangeSample
from april_ros import messages
from april_ros.run_node import EXECUTORS

DOMAIN = int(os.environ.get("APRIL_BENCH_DOMAIN", "61"))
#: (separate process, executor).
CONFIGURATIONS = ((False, "single"), (False, "multi"), (False, "events"), (True, "single"),
                  (True, "multi"), (True, "events"))


class Driver:
    """Publishes samples and times the corrections that answer them."""

    def __init__(self, node: Node):
        self.node = node
        self.pub = node.create_publisher(RangeSample, names.RANGES, 10)
        self.msg = RangeSample(sensors=list(SENSOR_NAMES), range=[0.05] * len(SENSOR_NAMES),
                               variance=[1e-6] * len(SENSOR_NAMES))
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
        self.msg.header.stamp = messages.time_from_nanoseconds(stamp_ns)
        with self.lock:
            self.sent[stamp_ns] = time.perf_counter()
        self.pub.publish(self.msg)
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


class RelayNode(Node):
    """The floor rclpy sets: a node that takes a range sample and answers it with a zero
    TwistStamped carrying its stamp, on the correction topic; no compliance law, no
    checks."""

    def __init__(self, **kwargs):
        super().__init__("bench_relay", **kwargs)
        self.pub = self.create_publisher(TwistStamped, names.TWIST_CORRECTION, 10)
        self.create_subscription(RangeSample, names.RANGES, self._on_sample, 10)

    def _on_sample(self, msg):
        out = TwistStamped()
        out.header.stamp = msg.header.stamp
        self.pub.publish(out)


def relay_main(executor: str) -> None:
    """Spin a RelayNode on ``executor`` until SIGTERM (the separate-process relay)."""
    import signal

    rclpy.init()
    stop = []
    signal.signal(signal.SIGTERM, lambda *_: stop.append(True))
    node = RelayNode()
    spinner = EXECUTORS[executor]()
    spinner.add_node(node)
    try:
        while not stop:
            spinner.spin_once(timeout_sec=0.1)
    finally:
        spinner.shutdown()
        node.destroy_node()
        rclpy.try_shutdown()


def _configure(controller: ComplianceControllerNode) -> None:
    controller.configure(law.make_config(True, ["rf", "lf"], law.frontal_gain(-5.0, -100.0)
                                         .ravel(), [0.05, 0.05], controller.ranges))


class Setup:
    """A driver, and a controller in this process or another, on one domain."""

    def __init__(self, executor: str, separate: bool, domain: int, relay: bool = False):
        env = dict(os.environ)
        rosenv.apply(env)
        env["ROS_DOMAIN_ID"] = str(domain)
        self.context = Context()
        rclpy.init(context=self.context, domain_id=domain)
        self.process = None
        driver_node = Node("bench_driver", context=self.context)
        self.driver = Driver(driver_node)
        if separate:
            self.spinner = EXECUTORS["single" if executor == "multi" else executor](
                context=self.context)
            command = ([sys.executable, __file__, "relay-node", "--executor", executor]
                       if relay else [sys.executable, "-m", "april_control.controller_node",
                                      "--executor", executor])
            self.process = subprocess.Popen(command, env=env, stdout=subprocess.DEVNULL,
                                            stderr=subprocess.DEVNULL)
            self.controller = None
        else:
            self.spinner = EXECUTORS[executor](context=self.context)
            if relay:
                self.controller = RelayNode(context=self.context)
            else:
                self.controller = ComplianceControllerNode(context=self.context)
                _configure(self.controller)
            self.spinner.add_node(self.controller)
        self.spinner.add_node(driver_node)
        self.stop = threading.Event()
        self.thread = threading.Thread(target=self._spin, daemon=True)
        self.thread.start()
        deadline = time.monotonic() + 20
        while driver_node.count_subscribers(names.RANGES) == 0 or \
                driver_node.count_publishers(names.TWIST_CORRECTION) == 0:
            if time.monotonic() > deadline:
                raise RuntimeError("the controller did not come up")
            time.sleep(0.05)
        if separate and not relay:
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


def measure_latency(separate: bool, executor: str, samples: int, domain: int,
                    relay: bool = False) -> dict:
    """The round trip of ``samples`` samples, one at a time: median and p99 (ms)."""
    setup = Setup(executor, separate, domain, relay)
    try:
        for k in range(samples):
            setup.driver.wait(setup.driver.send(k), 1.0)
        lat = setup.driver.latencies() * 1e3
    finally:
        setup.close()
    return {"median_ms": float(np.median(lat)), "p99_ms": float(np.percentile(lat, 99)),
            "answered": int(len(lat)), "n": samples}


def measure_rate(setup: "Setup", hz: int, seconds: float) -> dict:
    """On ``setup``, a sample every 1/hz s of wall time for ``seconds``, published by a
    wall timer of the driver's node on its executor (as a driver paced by its control
    period runs: in one process the controller shares that executor, and no other thread
    takes the interpreter); a sample is missed when its correction came more than a
    period after it was sent, or never."""
    pacer = RatePacer(setup.driver, hz, round(seconds * hz) + 1)
    timer = setup.driver.node.create_timer(1.0 / hz, pacer.tick)
    try:
        if not pacer.finished.wait(seconds + 30.0):
            raise RuntimeError(f"the {hz} Hz run did not end in {seconds + 30.0:g} s")
        setup.driver.wait(pacer.previous, 1.0)   # the last one's, before the next run
    finally:
        setup.driver.node.destroy_timer(timer)
    return {"hz": hz, "missed": pacer.missed_count(), "n": pacer.sent}


class RatePacer:
    """The driver's timer callback: publish sample k at its tick, and count the samples
    whose correction came more than a period after they were sent (or not at all)."""

    def __init__(self, driver: Driver, hz: int, samples: int):
        self.driver, self.period, self.samples = driver, 1.0 / hz, samples
        self.sent, self.previous, self.stamps = 0, None, []
        self.finished = threading.Event()

    def tick(self) -> None:
        if self.sent >= self.samples:
            self.finished.set()
            return
        self.previous = self.driver.send(self.sent)
        self.stamps.append(self.previous)
        self.sent += 1

    def missed_count(self) -> int:
        """The samples whose correction came more than a period after they were sent, or
        never (the driver's clock: perf_counter)."""
        with self.driver.lock:
            answered, sent = dict(self.driver.answered), dict(self.driver.sent)
        return sum(1 for stamp in self.stamps
                   if answered.get(stamp, np.inf) > sent[stamp] + self.period)


#: The rates a search tries, highest first (Hz).
RATES = (1000, 500, 200, 100, 50)
#: The most rates a search holds for the whole time (each hold costs that time).
MAX_HOLDS = 2


def search_rate(separate: bool, executor: str, domain: int, relay: bool,
                probe_seconds: float, hold_seconds: float, rates=RATES,
                max_holds: int = MAX_HOLDS, report=None) -> tuple:
    """The highest of ``rates`` held for ``hold_seconds`` with no late correction.

    Each rate, highest first, is probed for ``probe_seconds``; the first that passes is
    held for the whole time, and if that misses the next lower one is held too, without a
    probe, up to ``max_holds`` holds. One driver and controller (``Setup``) serve the
    whole search.

    Parameters
    ----------
    separate, executor, domain, relay
        The Setup: the controller in a process of its own, the executor's name, the
        ROS_DOMAIN_ID, a bare relay in place of the controller.
    probe_seconds, hold_seconds : float
        Wall time of a probe and of a hold (s).
    rates : sequence of int
        Rates to try (Hz), highest first.
    max_holds : int
    report : callable, optional
        ``report(text)`` with a line for each run.

    Returns
    -------
    held : int or None
        The rate held (Hz); None when no hold passed.
    tried : list of dict
        Each run's ``measure_rate`` result (``hz``, ``missed``, ``n``) with its
        ``seconds``, in order.
    """
    tried, holds = [], 0
    setup = Setup(executor, separate, domain, relay)

    def run(hz: int, seconds: float) -> dict:
        r = {**measure_rate(setup, hz, seconds), "seconds": seconds}
        tried.append(r)
        if report is not None:
            report(f"  {'two processes' if separate else 'one process':<13} {executor:<7} "
                   f"{'relay ' if relay else ''}{hz:5d} Hz: {r['missed']} missed of "
                   f"{r['n']} over {seconds:g} s")
        return r

    try:
        passed_probe = False
        for hz in rates:
            if not passed_probe:
                if run(hz, probe_seconds)["missed"]:
                    continue
                passed_probe = True
            holds += 1
            if not run(hz, hold_seconds)["missed"]:
                return hz, tried
            if holds == max_holds:
                break
        return None, tried
    finally:
        setup.close()


#: How late a wakeup may be (s) in the counts of ``wakeups``.
LATE_BY = (0.0005, 0.001, 0.002)


def wakeups(hz: int, seconds: float) -> dict:
    """The machine's own floor, with no ROS: a Python loop that sleeps to each tick of
    ``hz`` for ``seconds`` (absolute deadlines, as a driver's timer) and records how late
    it woke. A wakeup later than a period less the round trip already makes a late
    correction, whatever the middleware.

    Returns
    -------
    dict
        ``n`` ticks, ``median_ms``, ``p99_ms``, ``p999_ms``, ``max_ms`` of the lateness, and
        ``late`` (``{"0.5": count, "1": ..., "2": ...}``: wakeups later than LATE_BY ms).
    """
    period, n = 1.0 / hz, int(round(seconds * hz))
    late = np.empty(n)
    start = time.perf_counter() + period
    for k in range(n):
        due = start + k * period
        pause = due - time.perf_counter()
        if pause > 0:
            time.sleep(pause)
        late[k] = time.perf_counter() - due
    ms = late * 1e3
    return {"hz": hz, "n": n, "seconds": seconds, "median_ms": float(np.median(ms)),
            "p99_ms": float(np.percentile(ms, 99)), "p999_ms": float(np.percentile(ms, 99.9)),
            "max_ms": float(ms.max()),
            "late": {f"{1e3 * b:g}": int(np.sum(late > b)) for b in LATE_BY}}


def latency(samples: int, relay: bool) -> None:
    print("Range -> correction round trip (ms): median, p99, samples answered")
    for k, (separate, executor) in enumerate(CONFIGURATIONS):
        r = measure_latency(separate, executor, samples, DOMAIN + k, relay)
        where = "two processes" if separate else "one process  "
        print(f"  {where} {executor:<7} {'relay ' if relay else ''}median "
              f"{r['median_ms']:6.3f}  p99 {r['p99_ms']:7.3f}  {r['answered']}/{samples}",
              flush=True)


def rate(seconds: float, probe: float, rates: list, configurations=CONFIGURATIONS,
         relay: bool = False) -> None:
    print(f"Highest rate held for {seconds:g} s without a missed sample (each probed for "
          f"{probe:g} s first)")
    domain = DOMAIN + 10
    for separate, executor in configurations:
        if executor == "multi":   # not searched: its round trips (`latency`) take longer
            continue              # than the slowest rate's period
        held, _ = search_rate(separate, executor, domain, relay, probe, seconds,
                              sorted(rates, reverse=True),
                              report=lambda text: print(text, flush=True))
        domain += 1
        where = "two processes" if separate else "one process"
        print(f"  -> {executor}, {where}: {held} Hz held", flush=True)


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    sub = parser.add_subparsers(dest="what", required=True)
    lat = sub.add_parser("latency")
    lat.add_argument("--samples", type=int, default=2000)
    relay = sub.add_parser("relay-node", help="spin the relay (for a separate process)")
    relay.add_argument("--executor", choices=tuple(EXECUTORS), default="events")
    wake = sub.add_parser("wakeups", help="the machine's own floor: a bare Python loop "
                                          "woken every period, no ROS")
    wake.add_argument("--hz", type=int, default=1000)
    wake.add_argument("--seconds", type=float, default=60.0)
    hold = sub.add_parser("rate")
    hold.add_argument("--seconds", type=float, default=60.0, help="a hold's time (s)")
    hold.add_argument("--probe", type=float, default=3.0, help="a probe's time (s)")
    hold.add_argument("--rates", type=int, nargs="+", default=list(RATES),
                      help="rates to search (Hz), tried highest first")
    hold.add_argument("--executors", nargs="+", choices=tuple(EXECUTORS),
                      default=list(EXECUTORS))
    for p in (lat, hold):
        p.add_argument("--relay", action="store_true",
                       help="a bare relay in place of the controller: the floor rclpy sets")
    args = parser.parse_args()
    rosenv.apply(os.environ)
    if args.what == "relay-node":
        relay_main(args.executor)
    elif args.what == "latency":
        latency(args.samples, args.relay)
    elif args.what == "wakeups":
        r = wakeups(args.hz, args.seconds)
        print(f"{r['n']} wakeups at {args.hz} Hz over {args.seconds:g} s, no ROS: late by "
              f"median {r['median_ms']:.3f}, p99 {r['p99_ms']:.3f}, p99.9 "
              f"{r['p999_ms']:.3f}, max {r['max_ms']:.3f} ms; later than "
              + ", ".join(f"{b} ms: {c}" for b, c in r["late"].items()))
    else:
        rate(args.seconds, args.probe, args.rates,
             [c for c in CONFIGURATIONS if c[1] in args.executors], args.relay)


if __name__ == "__main__":
    main()
