"""What every APRIL action server shares: one goal at a time, waits that keep the goal's
deadline and say what they wait for, work off the executor, durations, and a log line
per severity.

A server's execute callback is a coroutine on the node's executor. What it waits for (a
service, a server, a message, work on a thread) it waits for with ``wait_until`` or
``off_executor``, which yield to the executor meanwhile and end the goal with a
``GoalEndError`` when the client cancels or the goal's ``Deadline`` passes, saying what it
was waiting for or doing.
"""

import time

from builtin_interfaces.msg import Duration
from rclpy.action import GoalResponse

from april_ros import waits

SUCCEEDED, ABORTED, CANCELED = "succeeded", "aborted", "canceled"
#: How often a wait looks again (s, wall).
POLL = 0.05
#: How often a wait for work on a thread looks whether it is done (s, wall).
WORK_POLL = 0.005


class GoalEndError(Exception):
    """A goal that cannot go on: its ``status`` (ABORTED or CANCELED), why, and the cause
    constant of the failure when it has one (april_sensing.observations)."""

    def __init__(self, status: str, message: str, cause: str = ""):
        super().__init__(message)
        self.status, self.cause = status, cause


class Deadline:
    """The wall-clock deadline of one goal: ``seconds`` from now (steady clock); and
    whether the goal was told to end before it (``stop``: the cell is stopping)."""

    def __init__(self, seconds: float):
        self.seconds = float(seconds)
        self.started = time.monotonic()
        self.at = self.started + self.seconds
        self.stopped = ""               # why the goal must end now ("" while it may go on)

    def stop(self, why: str) -> None:
        """End the goal now, for ``why``: its waits abort it with that message."""
        self.stopped = why or "stopped"

    @property
    def passed(self) -> bool:
        return time.monotonic() >= self.at

    @property
    def elapsed(self) -> float:
        """Wall s since the goal started."""
        return time.monotonic() - self.started


class SingleGoal:
    """An action server's gate of one goal at a time: ``on_goal`` is its goal callback
    (a goal that comes while one runs is rejected, with a warning naming ``what`` runs);
    the execute callback calls ``release`` when its goal ends.

    Parameters
    ----------
    node : rclpy.node.Node
    what : str
        What a goal is, in words ("a sensing goal").
    """

    def __init__(self, node, what: str):
        self.node, self.what = node, what
        self.busy = False

    def on_goal(self, _goal) -> GoalResponse:
        if self.busy:
            self.node.get_logger().warning(f"goal rejected: {self.what} is running (one at a "
                                           "time; cancel it first)")
            return GoalResponse.REJECT
        self.busy = True
        return GoalResponse.ACCEPT

    def release(self) -> None:
        self.busy = False


async def wait_until(node, handle, ready, deadline: Deadline, waiting_for: str,
                     on_wait=None, late: str | None = None, poll: float = POLL) -> None:
    """Yield to ``node``'s executor until ``ready()`` is true.

    Parameters
    ----------
    node : rclpy.node.Node
    handle : rclpy.action.server.ServerGoalHandle
    ready : callable
        ``ready() -> bool``.
    deadline : Deadline
        The goal's.
    waiting_for : str
        What is waited for, in words ("the /april/set_compliance service").
    on_wait : callable, optional
        ``on_wait(text)`` once, the first time it is not ready: the server says so in
        feedback (``text`` is ``"waiting for <waiting_for>"``).
    late : str, optional
        The abort's message past the deadline (default: ``timeout: still waiting for
        <waiting_for> after <seconds> s (the goal's timeout)``).

    Raises
    ------
    GoalEndError
        CANCELED when the client asks to cancel, ABORTED past the deadline or once it is
        stopped (``Deadline.stop``, its message).
    """
    told = False
    while not ready():
        if handle.is_cancel_requested:
            raise GoalEndError(CANCELED, f"canceled while waiting for {waiting_for}")
        if deadline.stopped:
            raise GoalEndError(ABORTED, f"{deadline.stopped} (while waiting for "
                                        f"{waiting_for})")
        if deadline.passed:
            raise GoalEndError(ABORTED, late or f"timeout: still waiting for {waiting_for} "
                                                f"after {deadline.seconds:g} s (the goal's "
                                                "timeout)")
        if not told:
            told = True
            if on_wait is not None:
                on_wait(f"waiting for {waiting_for}")
        await waits.sleep(node, poll)


async def off_executor(node, worker, handle, deadline: Deadline, doing: str, function,
                       *args):
    """``function(*args)`` on ``worker`` (a concurrent.futures executor), the node's
    executor free meanwhile; its result.

    Raises
    ------
    GoalEndError
        CANCELED when the client asks to cancel, ABORTED (``timeout: ... while
        <doing>``) past the deadline or once it is stopped (``Deadline.stop``): the work
        is left to finish on its thread, its result unused.
    """
    job = worker.submit(function, *args)
    while not job.done():
        if handle.is_cancel_requested:
            job.cancel()
            raise GoalEndError(CANCELED, f"canceled while {doing}")
        if deadline.stopped:
            job.cancel()
            raise GoalEndError(ABORTED, f"{deadline.stopped} (while {doing})")
        if deadline.passed:
            job.cancel()
            raise GoalEndError(ABORTED, f"timeout: the goal's {deadline.seconds:g} s passed "
                                   f"while {doing}")
        await waits.sleep(node, WORK_POLL)
    return job.result()


def end_goal(handle, status: str) -> None:
    """Set the goal's final status: SUCCEEDED, ABORTED or CANCELED."""
    {SUCCEEDED: handle.succeed, ABORTED: handle.abort, CANCELED: handle.canceled}[status]()


def duration(seconds: float) -> Duration:
    """A builtin_interfaces/Duration of ``seconds`` (negative: zero), to the nanosecond."""
    sec, nanosec = divmod(int(round(max(float(seconds), 0.0) * 1e9)), 1_000_000_000)
    return Duration(sec=sec, nanosec=nanosec)


# rclpy's logger takes one severity per call site: a site that logs at a second one
# raises. Each severity has its own site here.
def _debug(logger, text):
    logger.debug(text)


def _info(logger, text):
    logger.info(text)


def _warning(logger, text):
    logger.warning(text)


def _error(logger, text):
    logger.error(text)


_AT = {"debug": _debug, "info": _info, "warning": _warning, "error": _error}


def log(logger, severity: str, text: str) -> None:
    """Log ``text`` at ``severity`` (debug, info, warning or error)."""
    _AT[severity](logger, text)


def log_end(logger, status: str, text: str) -> None:
    """Log a goal's end: a success as info, anything else as a warning."""
    log(logger, "info" if status == SUCCEEDED else "warning", text)


def cancel_if_accepted(sending) -> None:
    """A done callback for ``send_goal_async``'s future whose goal is no longer wanted
    (its sender gave up waiting): the goal canceled if it was accepted."""
    handle = sending.result()
    if handle is not None and handle.accepted:
        handle.cancel_goal_async()
