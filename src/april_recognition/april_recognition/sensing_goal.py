"""One SenseFeature goal sent by a Recognize server and waited for (the ROS shell of a
recognition's sensing: rclpy action client futures; april_recognition.recognize_server
uses it for Recognize and RecognizeScene alike).

What it keeps, in wall time:

- A goal neither accepted nor rejected within ACCEPT_WAIT is sent again (a sensing server
  restarted may not have matched the first request: the old server is in the graph until
  its DDS lease ends, 20 s with Fast DDS's defaults); the first is canceled if it comes.
- The goal's feedback is its server's heartbeat (april_description.names
  SENSE_FEEDBACK_PERIOD): none for SENSING_SILENCE ends the wait, ``sensing server
  silent``, the goal canceled.
- The recognition's deadline: the sensing goal was given what was left of it as its
  timeout; SENSING_GRACE past it, the goal is canceled and its end waited for as long
  again.
- The cell stopping (``deadline.stopped``): the goal canceled, not waited for.

Every end but the goal's own raises april_ros.actions.GoalEndError saying what it was.
"""

import time

from april_description import names
from april_ros import actions, waits
from april_ros.actions import ABORTED, CANCELED, GoalEndError

#: How long past the recognition's deadline a sensing goal's result is waited for (s):
#: its server, given what was left as the goal's timeout, ends it by then, and is taken
#: for stuck if not; and how long its cancel then is.
SENSING_GRACE = 2.0
#: A sensing goal not accepted (nor rejected) within this long (s of wall time) is sent
#: again: a sensing server restarted may not have matched the first request yet (the old
#: one is in the graph until its DDS lease ends); the first is canceled if it comes.
ACCEPT_WAIT = 2.0


async def run(node, client, handle, deadline, msg, text: str, track):
    """Send ``msg`` (a SenseFeature.Goal) on ``client`` for the recognition goal ``handle``
    and wait for its end within ``deadline`` (april_ros.actions.Deadline).

    Parameters
    ----------
    node : rclpy.node.Node
        The server's (its executor runs the waits; its logger says what was sent again).
    client : rclpy.action.ActionClient
    handle : the recognition's goal handle (its cancel request is seen)
    deadline : april_ros.actions.Deadline
    msg : april_interfaces.action.SenseFeature.Goal
    text : str
        What the goal senses, in words (for the messages).
    track : callable
        ``track(goal_handle)`` once the sensing goal is accepted, ``track(None)`` once it
        is no longer in flight: the server cancels what it tracks on a cancel of its own.

    Returns
    -------
    The sensing goal's result response (``status``, ``result``).
    """
    heard = [time.monotonic()]          # the sensing goal's last feedback (wall s)
    while True:
        sending = client.send_goal_async(
            msg, feedback_callback=lambda _f: heard.__setitem__(0, time.monotonic()))
        left = deadline.at - time.monotonic()
        await waits.until(node, lambda s=sending: s.done() or bool(deadline.stopped),
                          max(min(left, ACCEPT_WAIT), 0.0), actions.POLL)
        if sending.done() or deadline.stopped or left <= ACCEPT_WAIT:
            break
        sending.add_done_callback(actions.cancel_if_accepted)
        node.get_logger().warning(f"the sensing goal for {text} was not answered within "
                                  f"{ACCEPT_WAIT:g} s: sent again")
    if not sending.done():          # a server gone, or the cell stopping: not waited
        sending.add_done_callback(actions.cancel_if_accepted)
        raise GoalEndError(ABORTED, deadline.stopped or (
            f"timeout: the {names.SENSE_FEATURE} server did not answer the goal for "
            f"{text} within the goal's {deadline.seconds:g} s"))
    sent = sending.result()
    if not sent.accepted:
        raise GoalEndError(ABORTED, f"the sensing server rejected the goal for {text} "
                                    "(it runs another goal)")
    track(sent)
    try:
        return await _result(node, handle, deadline, sent, text, heard)
    finally:
        track(None)


async def _result(node, handle, deadline, sent, text: str, heard: list):
    if handle.is_cancel_requested:         # canceled while the goal was being sent
        sent.cancel_goal_async()
    pending = sent.get_result_async()
    heard[0] = time.monotonic()

    def silent() -> bool:
        return time.monotonic() - heard[0] > names.SENSING_SILENCE

    if not await waits.until(node, lambda: pending.done() or deadline.stopped or silent(),
                             deadline.at - time.monotonic() + SENSING_GRACE, actions.POLL):
        # Stuck: canceled, and its end waited for as long again (the next recognition
        # would find its server busy).
        canceling = sent.cancel_goal_async()
        await waits.until(node, lambda: canceling.done() and pending.done(),
                          SENSING_GRACE, actions.POLL)
        status = CANCELED if handle.is_cancel_requested else ABORTED
        raise GoalEndError(status, f"timeout: the goal's {deadline.seconds:g} s passed "
                                   f"while sensing {text}, whose server did not end it; "
                                   "its goal canceled (its server stops the robot)")
    if not pending.done() and silent():      # its server gone (killed, or hung)
        sent.cancel_goal_async()
        raise GoalEndError(ABORTED, f"sensing server silent: no feedback for "
                                    f"{names.SENSING_SILENCE:g} s while sensing {text} "
                                    "(its process gone or hung); its goal canceled, the "
                                    "driver stops the robot once its commands go stale")
    if deadline.stopped:                # its end not waited for: the cell stops
        if not pending.done():
            sent.cancel_goal_async()        # again, if it came before it was sent
        raise GoalEndError(ABORTED, f"{deadline.stopped} (while sensing {text}; its "
                                    "goal canceled, its server stops the robot)")
    return pending.result()
