"""Waiting inside an async callback without blocking the executor.

An action's execute callback that waits for a service, a server or a message must let the
executor run the callbacks that bring it; ``sleep`` yields to it for a while of wall time,
``until`` until something is ready or a while has passed.
"""

import time

from rclpy.clock import Clock, ClockType
from rclpy.task import Future

#: The wall clock the waits run on (a silent simulator also stops simulated time).
WALL = ClockType.STEADY_TIME


async def sleep(node, seconds: float, clock: Clock | None = None) -> None:
    """Yield to ``node``'s executor for ``seconds`` s of wall time (steady clock unless
    ``clock`` is given), from an async callback."""
    tick = Future()
    timer = node.create_timer(seconds, lambda: tick.done() or tick.set_result(True),
                              clock=clock or Clock(clock_type=WALL))
    try:
        await tick
    finally:
        node.destroy_timer(timer)


async def until(node, ready, seconds: float, poll: float = 0.05) -> bool:
    """Yield to ``node``'s executor until ``ready()`` or ``seconds`` s of wall time have
    passed, looking every ``poll`` s, from an async callback; whether it is ready."""
    end = time.monotonic() + seconds
    while not ready() and time.monotonic() < end:
        await sleep(node, poll)
    return bool(ready())
