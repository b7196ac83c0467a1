"""One SenseFeature goal sent by a Recognize server and waited for (the ROS shell of a
recognition's sensing: rclpy action client futures; april_recognition.recognize_server
uses it for Recognize and RecognizeScene alike).

What it keeps, in wall time:

- A goal neither accepted nor rejected within ACCEPT_WAIT is sent again (a sensing server
  restarted may not have matched the first request: the old server is in the graph until
  its DDS lease ends, 20 s with Fast DDS's defaults); whichever sending is accepted first
  is the goal, any other canceled if it is accepted too. A sending rejected while an
  earlier one is unanswered may mean the server runs that one, its acceptance lost: the
  server's goals are canceled (``cancel_all``) before the next sending.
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
from april_sensing import observations as ob

#: How long past the recognition's deadline a sensing goal's result is waited for (s):
#: its server, given what was left as the goal's timeout, ends it by then, and is taken
#: for stuck if not; and how long its cancel then is.
SENSING_GRACE = 2.0
#: A sensing goal not accepted (nor rejected) within this long (s of wall time) is sent
#: again: a sensing server restarted may not have matched the first request yet (the old
#: one is in the graph until its DDS lease ends); the first is canceled if it comes.
ACCEPT_WAIT = 2.0


async def run(node, client, handle, deadline, msg, text: str, track, cancel_all=None):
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
    cancel_all : callable, optional
        Cancels every goal of the sensing server (action_msgs CancelGoal, a zero goal id)
        and returns the call's future: called when a goal sent again is rejected while an
        earlier sending of it is still unanswered (the server may run that one, its
        acceptance lost on the way back: a goal no one waits for, moving the robot); the
        next sending waits for its answer.

    Returns
    -------
    The sensing goal's result response (``status``, ``result``).
    """
    heard = [time.monotonic()]          # the sensing goal's last feedback (wall s)
    sendings, cut = [], 0               # the sendings; those before ``cut`` canceled

    def accepted():
        return next((s for s in sendings[cut:] if s.done() and s.result().accepted), None)

    def answered() -> bool:
        return accepted() is not None or all(s.done() for s in sendings[cut:])

    while True:
        sendings.append(client.send_goal_async(
            msg, feedback_callback=lambda _f: heard.__setitem__(0, time.monotonic())))
        left = deadline.at - time.monotonic()
        await waits.until(node, lambda: answered() or bool(deadline.stopped),
                          max(min(left, ACCEPT_WAIT), 0.0), actions.POLL)
        if answered() or deadline.stopped or left <= ACCEPT_WAIT:
            break
        live = sendings[cut:]
        orphan = (cancel_all is not None and any(not s.done() for s in live)
                  and any(s.done() and not s.result().accepted for s in live))
        if orphan:              # refused, an earlier one unanswered: the server may run it
            for s in live:
                s.add_done_callback(actions.cancel_if_accepted)
            cut = len(sendings)
            canceling = cancel_all()
            await waits.until(node, lambda c=canceling: c.done() or bool(deadline.stopped),
                              max(min(deadline.at - time.monotonic(), ACCEPT_WAIT), 0.0),
                              actions.POLL)
        node.get_logger().warning(
            f"the sensing goal for {text} was not answered within {ACCEPT_WAIT:g} s"
            + ("; the server refused it again, busy: its goals canceled" if orphan else "")
            + ": sent again")
    chosen = accepted()
    for s in sendings:
        if s is not chosen:             # one accepted later is canceled
            s.add_done_callback(actions.cancel_if_accepted)
    if chosen is None and not all(s.done() for s in sendings[cut:]):
        # A server gone, or the cell stopping: not waited.
        raise GoalEndError(ABORTED, deadline.stopped or (
            f"timeout: the {names.SENSE_FEATURE} server did not answer the goal for "
            f"{text} within the goal's {deadline.seconds:g} s"))
    if chosen is None:
        raise GoalEndError(ABORTED, f"the sensing server rejected the goal for {text} "
                                    "(it runs another goal)")
    sent = chosen.result()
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
        raise GoalEndError(ABORTED, f"{ob.SENSING_SILENT}: no feedback for "
                                    f"{names.SENSING_SILENCE:g} s while sensing {text} "
                                    "(its process gone or hung); its goal canceled, the "
                                    "driver stops the robot once its commands go stale",
                           cause=ob.SENSING_SILENT)
    if deadline.stopped:                # its end not waited for: the cell stops
        if not pending.done():
            sent.cancel_goal_async()        # again, if it came before it was sent
        raise GoalEndError(ABORTED, f"{deadline.stopped} (while sensing {text}; its "
                                    "goal canceled, its server stops the robot)")
    return pending.result()
