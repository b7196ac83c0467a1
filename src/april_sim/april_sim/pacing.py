"""The simulator's synchronous pacing: when the next step may run (pure Python).

In synchronous mode the simulator steps as fast as the loop it closes answers, so that a
closed-loop run is the same however fast the machine is:

- Before the first step it waits for a compliance controller (a publisher of the
  corrections) and a subscriber of the ranges, so that no reading is lost to discovery;
  at most ``start_timeout`` of wall time, then it steps on (a controller that comes later
  is waited for from then on).
- Then step k+1 waits for the correction stamped with step k's time, up to
  ``sync_timeout`` of wall time; without a correction publisher it steps on, as in
  lockstep. Once a step went on without its command, the next ones wait only LATE_WAIT
  for theirs, until one comes in step again: a controller that died is still in the
  graph until DDS sees it gone (seconds), and a robot whose correction stopped must not
  take a second of wall time a step to halt.
- The nominal twist is waited for the same way while its source keeps step (its last
  twist was stamped with the step before); an unstamped one (stamp 0) ends that.

The clock is injected (``time.monotonic`` by default), so the rules are tested without
ROS and without sleeping. Times: simulated s for stamps, wall s for the timeouts.
"""

import time
from dataclasses import dataclass

#: Slack (s) in comparing a stamp with a step's time.
STAMP_SLACK = 1e-9
#: The wall-clock wait (s) for a step's command once a step went on without its own.
LATE_WAIT = 0.05


@dataclass(frozen=True)
class Decision:
    """Whether the step may run, and what to log about it.

    ``log`` is ``(level, text)`` with level ``"info"`` or ``"warning"``, or None;
    ``throttled`` says the text repeats and may be throttled.
    """

    ready: bool
    log: tuple | None = None
    throttled: bool = False


class SynchronousPacer:
    """The rules of synchronous mode for one simulator.

    Parameters
    ----------
    period : float
        The control period (s of simulated time).
    start_timeout, sync_timeout : float
        Wall-clock waits (s) for a controller before the first step and for a step's
        commands.
    clock : callable, optional
        Wall clock in s; ``time.monotonic`` by default.
    """

    def __init__(self, period: float, start_timeout: float, sync_timeout: float,
                 clock=time.monotonic):
        self.period, self.start_timeout, self.sync_timeout = period, start_timeout, sync_timeout
        self.clock = clock
        self.created = clock()
        self.waiting_since = None
        self.misses = 0
        self.late = False               # the last step went on without its command

    def ready(self, step_count: int, sim_time: float, controller: bool, listening: bool,
              last_correction: float, last_nominal: float) -> Decision:
        """Whether the next step may run.

        Parameters
        ----------
        step_count : int
            Steps made so far.
        sim_time : float
            Simulated time of the last step's state (s): the stamp of what it published.
        controller : bool
            A correction publisher is present.
        listening : bool
            The ranges have a subscriber.
        last_correction, last_nominal : float
            Stamps (s) of the latest correction and nominal twist received (-inf for none;
            0 for an unstamped nominal twist).
        """
        if step_count == 0:
            if controller and listening:
                return Decision(True)
            if self.clock() - self.created >= self.start_timeout:
                return Decision(True, ("info", "synchronous mode: no compliance controller "
                                               f"after {self.start_timeout:g} s; stepping on, "
                                               "and waiting for its corrections once one "
                                               "publishes"))
            return Decision(False, ("info", "synchronous mode: waiting for a compliance "
                                            "controller (a publisher of the corrections)"),
                            throttled=True)
        nominal_in_step = (last_nominal > 0.0
                           and last_nominal >= sim_time - self.period - STAMP_SLACK)
        correction_in = not controller or last_correction >= sim_time - STAMP_SLACK
        nominal_in = not nominal_in_step or last_nominal >= sim_time - STAMP_SLACK
        if correction_in and nominal_in:
            self.waiting_since = None
            self.late = False
            return Decision(True)
        now = self.clock()
        if self.waiting_since is None:
            self.waiting_since = now
            return Decision(False)
        wait = min(LATE_WAIT, self.sync_timeout) if self.late else self.sync_timeout
        if now - self.waiting_since < wait:
            return Decision(False)
        self.misses += 1
        self.late = True
        self.waiting_since = None
        what = "correction" if not correction_in else "nominal twist"
        return Decision(True, ("warning", f"no {what} for t = {sim_time:.3f} s within "
                                          f"{wait:g} s; stepping on "
                                          f"({self.misses} missed)"), throttled=True)
