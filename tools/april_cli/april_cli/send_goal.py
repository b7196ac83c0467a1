"""``april send-goal ACTION TYPE GOAL``: what ``ros2 action send_goal -f`` does.

Fills the goal from YAML, waits for the server (with a time limit, so that a wrong name
fails instead of hanging), prints feedback as it comes and the result. Ctrl-C cancels the
goal, as ros2 does. A goal neither accepted nor rejected within RESEND_WAIT is sent again
(a server just restarted may not have matched the first request: the old one stays in
the graph until its DDS lease ends); whichever sending is answered first is the goal, and
any other accepted later is canceled.
"""

import time

from action_msgs.msg import GoalStatus
from rclpy.action import ActionClient

from april_cli.errors import CliError
from april_cli.interfaces import (
    get_interface,
    message_to_yaml,
    parse_yaml_mapping,
    set_message_fields,
)
from april_cli.session import session

STATUS_NAMES = {
    value: name[len("STATUS_"):]
    for name, value in vars(GoalStatus).items()
    if name.startswith("STATUS_")
}


#: A goal unanswered for this long (s of wall time) is sent again.
RESEND_WAIT = 2.0
#: How long the sendings not taken are waited for at most, so that one accepted is
#: canceled before the command goes on (s of wall time).
SETTLE_WAIT = 2.0


def first_answer(send, spin, timeout: float, wait: float = RESEND_WAIT,
                 clock=time.monotonic):
    """The goal's answer: of the sendings ``send()`` makes (each a future of a goal
    handle), one more every ``wait`` s until one is answered or ``timeout`` s pass (after a
    Ctrl-C or a refusal, none more: the answers are still waited for, so that an accepted
    goal can be canceled), the first accepted, or a refusal once none is pending. The
    others are canceled once accepted; they are waited for SETTLE_WAIT s at most for that
    (best effort: one answered later still runs). ``clock()`` is the wall time (s).
    Returns the answer's future, or None (none within ``timeout``)."""
    sendings = []
    end = clock() + timeout

    def taken():
        done = [f for f in sendings if f.done()]
        accepted = next((f for f in done if f.result().accepted), None)
        if accepted is not None or len(done) < len(sendings):
            return accepted
        return done[0] if done else None        # all refused: the first refusal

    while True:
        if sendings:
            print(f"No answer to the goal within {wait:g} s: sending it again.", flush=True)
        sendings.append(send())
        left = end - clock()
        more = left > wait and not spin.interrupted.is_set()
        spin.until(lambda: taken() is not None, max(min(wait, left) if more else left, 0.0),
                   stop_on_interrupt=False)
        if taken() is not None or not more:
            break
        # A Ctrl-C meanwhile, or a sending refused while an earlier one is unanswered (the
        # server may run that one, its acceptance not yet here): none more, the answers
        # waited for.
        if spin.interrupted.is_set() or any(f.done() for f in sendings):
            spin.until(lambda: taken() is not None, max(end - clock(), 0.0),
                       stop_on_interrupt=False)
            break
    answer = taken()
    if answer is None and any(f.done() for f in sendings):
        answer = next(f for f in sendings if f.done())      # refused, others unanswered
    for f in sendings:
        if f is not answer:
            f.add_done_callback(_cancel_if_accepted)
    spin.until(lambda: all(f.done() for f in sendings), SETTLE_WAIT, stop_on_interrupt=False)
    return answer


def _cancel_if_accepted(sending) -> None:
    try:
        handle = sending.result()
    except Exception:  # noqa: BLE001  (a sending that failed: nothing to cancel)
        return
    if handle is not None and handle.accepted:
        handle.cancel_goal_async()


def _indent(text: str) -> str:
    return "".join("    " + line + "\n" for line in text.splitlines())


def send_goal(action_name: str, type_name: str, goal_yaml: str, server_timeout: float) -> int:
    """Send one goal and report it; returns the exit status (0 only if it succeeded)."""
    action_type = get_interface(type_name, "action")
    goal = action_type.Goal()
    set_message_fields(goal, parse_yaml_mapping(goal_yaml, "goal"))

    with session("april_send_goal") as (node, spin):
        return _send(node, spin, action_type, action_name, goal, server_timeout)


def _send(node, spin, action_type, action_name, goal, server_timeout) -> int:
    client = ActionClient(node, action_type, action_name)
    print("Waiting for an action server to become available...", flush=True)
    if not spin.until(client.server_is_ready, server_timeout):
        if spin.interrupted.is_set():
            return 130
        raise CliError(f"no action server '{action_name}' answered within {server_timeout:g} s")
    print("Sending goal:\n" + _indent(message_to_yaml(goal)), flush=True)

    def on_feedback(message):
        print("Feedback:\n" + _indent(message_to_yaml(message.feedback)), flush=True)

    future = first_answer(lambda: client.send_goal_async(goal, feedback_callback=on_feedback),
                          spin, server_timeout)
    if future is None:
        raise CliError(
            f"action server '{action_name}' did not answer the goal within {server_timeout:g} s")
    handle = future.result()
    if not handle.accepted:
        print("Goal was rejected.", flush=True)
        return 1
    print(f"Goal accepted with ID: {bytes(handle.goal_id.uuid).hex()}\n", flush=True)
    result_future = handle.get_result_async()
    if not spin.until(result_future.done):
        print("Canceling goal...", flush=True)
        cancel = handle.cancel_goal_async()
        if not spin.until(cancel.done, 5.0, stop_on_interrupt=False) \
                or not cancel.result().goals_canceling:
            print("The server did not accept the cancel; the goal goes on.", flush=True)
            return 1
        if not spin.until(result_future.done, 5.0, stop_on_interrupt=False):
            print("Goal canceling; no result within 5 s.", flush=True)
            return 1
    response = result_future.result()
    print("Result:\n" + _indent(message_to_yaml(response.result)), flush=True)
    status = STATUS_NAMES.get(response.status, str(response.status))
    print(f"Goal finished with status: {status}", flush=True)
    return 0 if response.status == GoalStatus.STATUS_SUCCEEDED else 1
