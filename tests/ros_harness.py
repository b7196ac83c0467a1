"""The node-test harness: a pytest plugin (loaded by conftest.py).

Each test that asks for ``ros`` gets its own rclpy Context on a ROS_DOMAIN_ID of its own
(reserved through domain_coordinator, so two runs on one machine never cross) and an
executor spun in a background thread. The teardown always stops the executor, joins its
thread, destroys the nodes and shuts the context down, even when the test failed.

Waiting is always bounded: ``ros.wait_for`` and ``ros.result`` fail the test with a message
when their time runs out, so a callback that never returns makes a test fail rather than
hang. pytest-timeout (``timeout_method = "thread"``) is the last guard.
"""

import os
import queue
import shutil
import subprocess
import sys
import threading
import time
from collections.abc import Callable

import pytest
import rclpy
from domain_coordinator import domain_id as reserve_domain_id
from rclpy.context import Context
from rclpy.executors import Executor, MultiThreadedExecutor
from rclpy.node import Node

from april_cli import rosenv
from april_ros.run_node import DEFAULT_EXECUTOR, EXECUTORS, destroy_nodes

#: The executors the nodes run on: rclpy's default and the EventsExecutor
#: (rclpy.experimental), the cell's default (april_ros.run_node.DEFAULT_EXECUTOR). Every
#: node test runs on the latter; tests/test_ros_surface.py holds each node's ROS surface
#: to both.
SPIN_EXECUTORS = ("single", "events")

#: How long teardown waits for the spin thread and running callbacks, s (the harness's
#: own tests shorten it for the sessions they run, where a callback hangs on purpose).
TEARDOWN_TIMEOUT = float(os.environ.get("APRIL_TEARDOWN_TIMEOUT", "5.0"))


class DaemonThreadPool:
    """The ``submit`` of a thread pool whose workers are daemon threads.

    rclpy's MultiThreadedExecutor runs callbacks in a ThreadPoolExecutor, whose threads the
    interpreter joins at exit: one hung callback would keep the test process alive forever.
    With daemon workers the failing test is reported and the process still ends.
    """

    def __init__(self, num_threads: int):
        self._tasks: queue.SimpleQueue = queue.SimpleQueue()
        self.busy = 0
        self._lock = threading.Lock()
        for i in range(num_threads):
            threading.Thread(target=self._work, name=f"ros-harness-worker-{i}",
                             daemon=True).start()

    def _work(self):
        while True:
            task = self._tasks.get()
            if task is None:
                return
            with self._lock:
                self.busy += 1
            try:
                task()
            finally:
                with self._lock:
                    self.busy -= 1

    def submit(self, task):
        self._tasks.put(task)

    def stop(self, num_threads: int):
        for _ in range(num_threads):
            self._tasks.put(None)


class HarnessMultiThreadedExecutor(MultiThreadedExecutor):
    """A MultiThreadedExecutor on daemon workers (see DaemonThreadPool)."""

    def __init__(self, num_threads: int, *, context: Context):
        super().__init__(num_threads, context=context)
        self._executor.shutdown(wait=False)
        self._num_threads = num_threads
        self._executor = DaemonThreadPool(num_threads)

    @property
    def busy_callbacks(self) -> int:
        return self._executor.busy

    def stop_workers(self):
        self._executor.stop(self._num_threads)


class RosHarness:
    """One test's ROS world: a context, a domain id, an executor spinning in a thread.

    Attributes
    ----------
    context : rclpy.context.Context
    domain_id : int
        The ROS_DOMAIN_ID of this test; ``env`` carries it to subprocesses.
    executor : rclpy.executors.Executor
    """

    def __init__(self, domain_id: int, executor: str):
        self.domain_id = domain_id
        self.context = Context()
        rclpy.init(context=self.context, domain_id=domain_id)
        self.executor_kind = executor
        self.executor: Executor = (
            HarnessMultiThreadedExecutor(4, context=self.context) if executor == "multi"
            else EXECUTORS[executor](context=self.context)
        )
        self.nodes: list[Node] = []
        self.processes: list[subprocess.Popen] = []
        self._stop = threading.Event()
        self.spin_error: BaseException | None = None
        self._in_callback = threading.Event()
        self._thread = threading.Thread(target=self._spin, name="ros-harness-spin", daemon=True)
        self._thread.start()

    def _spin(self):
        try:
            while not self._stop.is_set() and self.context.ok():
                self.executor.spin_once(timeout_sec=0.05)
        except BaseException as error:      # a callback raised: no node is spun any more;
            self.spin_error = error         # the waits and the teardown report it

    @property
    def env(self) -> dict[str, str]:
        """The environment for a subprocess of this test: its domain, the project settings."""
        env = dict(os.environ)
        rosenv.apply(env)
        env["ROS_DOMAIN_ID"] = str(self.domain_id)
        env["PYTHONUNBUFFERED"] = "1"
        return env

    def node(self, name: str, **kwargs) -> Node:
        """A plain node on this test's context, spun by its executor."""
        return self.add(Node(name, context=self.context, **kwargs))

    def add(self, node: Node) -> Node:
        """Spin ``node`` (made on ``self.context``) and destroy it at teardown."""
        self.nodes.append(node)
        self.executor.add_node(node)
        return node

    def popen(self, args: list[str], **kwargs) -> subprocess.Popen:
        """Start a process on this test's domain; teardown ends it (it alone, by its pid)."""
        proc = subprocess.Popen(args, env=self.env, stdout=subprocess.PIPE,
                                stderr=subprocess.PIPE, text=True, **kwargs)
        self.processes.append(proc)
        return proc

    def run(self, args: list[str], timeout: float = 30.0) -> subprocess.CompletedProcess:
        """Run a process on this test's domain to its end, bounded by ``timeout`` s."""
        return subprocess.run(args, env=self.env, capture_output=True, text=True,
                              timeout=timeout, check=False)

    def run_all(self, commands: list, timeout: float = 30.0) -> list:
        """Run several processes on this test's domain at once, each to its end, bounded
        by ``timeout`` s: their CompletedProcess, in order."""
        started = [subprocess.Popen(args, env=self.env, stdout=subprocess.PIPE,
                                    stderr=subprocess.PIPE, text=True) for args in commands]
        done = []
        try:
            for proc in started:
                out, err = proc.communicate(timeout=timeout)
                done.append(subprocess.CompletedProcess(proc.args, proc.returncode, out, err))
        finally:
            for proc in started:
                if proc.poll() is None:
                    proc.kill()
                    proc.wait()
        return done

    def wait_for(self, predicate: Callable[[], bool], timeout: float = 5.0,
                 what: str = "the condition") -> None:
        """Poll ``predicate`` until true; fail the test after ``timeout`` s naming ``what``."""
        deadline = time.monotonic() + timeout
        while not predicate():
            if self.spin_error is not None:
                pytest.fail(f"a callback raised {self.spin_error!r} and ended the spin while "
                            f"waiting for {what}")
            if time.monotonic() > deadline:
                pytest.fail(f"timed out after {timeout:g} s waiting for {what}")
            time.sleep(0.01)

    def result(self, future, timeout: float = 5.0, what: str = "the future"):
        """The result of an rclpy future spun by the harness, failing after ``timeout`` s."""
        self.wait_for(future.done, timeout, what)
        return future.result()

    def close(self) -> list[str]:
        """Tear everything down; returns the problems found (empty when all went well)."""
        problems = []
        for proc in self.processes:
            if proc.poll() is None:
                proc.terminate()
                try:
                    proc.wait(timeout=TEARDOWN_TIMEOUT)
                except subprocess.TimeoutExpired:
                    proc.kill()
                    proc.wait()
                    problems.append(f"process {proc.args!r} ignored SIGTERM and was killed")
        self._stop.set()
        self._thread.join(TEARDOWN_TIMEOUT)
        if self._thread.is_alive():
            problems.append(f"a callback still ran after {TEARDOWN_TIMEOUT:g} s (spin thread)")
        if isinstance(self.executor, HarnessMultiThreadedExecutor):
            deadline = time.monotonic() + TEARDOWN_TIMEOUT
            while self.executor.busy_callbacks and time.monotonic() < deadline:
                time.sleep(0.01)
            if self.executor.busy_callbacks:
                problems.append(
                    f"{self.executor.busy_callbacks} callback(s) still ran after "
                    f"{TEARDOWN_TIMEOUT:g} s (worker threads left behind as daemons)"
                )
            self.executor.stop_workers()
        if not problems:
            self.executor.shutdown()
            # With their action servers and clients: their DDS entities would answer the
            # next test that reuses this domain id.
            destroy_nodes(self.nodes)
        self.context.try_shutdown()
        if self.spin_error is not None:
            problems.append(f"a callback raised {self.spin_error!r} and ended the spin")
        return problems


def _make_harness(request, executor: str):
    with reserve_domain_id() as domain:
        harness = RosHarness(domain, executor)
        try:
            yield harness
        finally:
            problems = harness.close()
            if problems and not getattr(request.node, "rep_call_failed", False):
                pytest.fail("harness teardown: " + "; ".join(problems))


@pytest.fixture
def ros(request):
    """A RosHarness on the executor the nodes run on by default."""
    yield from _make_harness(request, DEFAULT_EXECUTOR)


@pytest.fixture(params=SPIN_EXECUTORS)
def ros_each(request):
    """A RosHarness on each executor the nodes run on (the test runs once per executor):
    for the tests of what the executor changes."""
    yield from _make_harness(request, request.param)


@pytest.fixture
def ros_mt(request):
    """A RosHarness with a MultiThreadedExecutor (for servers that wait on other callbacks)."""
    yield from _make_harness(request, "multi")


@pytest.hookimpl(wrapper=True)
def pytest_runtest_makereport(item, call):
    report = yield
    if call.when == "call" and report.failed:
        item.rep_call_failed = True
    return report


def pytest_configure(config):
    # Every process the suite starts inherits these; the test of the setting checks them.
    rosenv.apply(os.environ)
    os.environ.setdefault("PYTHONDONTWRITEBYTECODE", "1")
    config.addinivalue_line("markers", "slow: takes more than a few seconds")


def april_command() -> list[str]:
    """The ``april`` console script users run (the module, where it is not installed)."""
    script = shutil.which("april")
    return [script] if script else [sys.executable, "-m", "april_cli.main"]
