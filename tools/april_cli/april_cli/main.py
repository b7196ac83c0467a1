"""Entry point of the ``april`` command."""

import argparse
import sys

from april_cli import rosenv
from april_cli.errors import CliError


def _parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="april",
        description="ros2 run / action send_goal / service call / topic echo for machines "
        "without ros2cli. "
        "On a full ROS 2 Jazzy install, use ros2 itself.",
    )
    sub = parser.add_subparsers(dest="verb", required=True, metavar="VERB")

    run = sub.add_parser("run", help="run an executable of a package (ros2 run)")
    run.add_argument("package")
    run.add_argument("executable")
    run.add_argument("args", nargs=argparse.REMAINDER, help="passed to the executable")

    goal = sub.add_parser("send-goal", help="send an action goal (ros2 action send_goal -f)")
    goal.add_argument("action_name", help="e.g. /april/sense_feature")
    goal.add_argument("action_type", help="e.g. april_interfaces/action/SenseFeature")
    goal.add_argument("goal", nargs="?", default="{}", help="the goal as YAML")
    goal.add_argument("-f", "--feedback", action="store_true",
                      help="accepted for ros2 compatibility; feedback is always printed")
    goal.add_argument("--server-timeout", type=float, default=10.0, metavar="S",
                      help="how long to wait for the action server (default 10 s)")

    call = sub.add_parser("call", help="call a service (ros2 service call)")
    call.add_argument("service_name", help="e.g. /april/set_compliance")
    call.add_argument("service_type", help="e.g. april_interfaces/srv/SetCompliance")
    call.add_argument("request", nargs="?", default="{}", help="the request as YAML")
    call.add_argument("--timeout", type=float, default=10.0, metavar="S",
                      help="how long to wait for the service and its answer (default 10 s)")

    echo = sub.add_parser("echo", help="print the messages of a topic (ros2 topic echo)")
    echo.add_argument("topic")
    echo.add_argument("message_type", nargs="?", help="e.g. sensor_msgs/msg/Range")
    echo.add_argument("--once", action="store_true", help="print one message and exit")
    echo.add_argument("-n", "--count", type=int, default=0, metavar="N",
                      help="exit after N messages")
    echo.add_argument("--timeout", type=float, default=0.0, metavar="S",
                      help="fail when no message came for S seconds (default: wait forever)")
    echo.add_argument("--wait", type=float, default=5.0, metavar="S",
                      help="how long to wait for a publisher when no type is given (5 s)")
    return parser


def main(argv: list[str] | None = None) -> int:
    """Run the ``april`` command; returns the exit status."""
    args = _parser().parse_args(argv)
    try:
        rosenv.apply()
        if args.verb == "run":
            from april_cli.run import run
            run(args.package, args.executable, args.args)
            return 0
        if args.verb == "send-goal":
            from april_cli.send_goal import send_goal
            return send_goal(args.action_name, args.action_type, args.goal, args.server_timeout)
        if args.verb == "call":
            from april_cli.call import call
            return call(args.service_name, args.service_type, args.request, args.timeout)
        from april_cli.echo import echo
        return echo(args.topic, args.message_type, 1 if args.once else args.count,
                    args.timeout, args.wait)
    except CliError as err:
        print(f"april: error: {err}", file=sys.stderr)
        return 1
    except (OSError, ValueError) as err:
        print(f"april: error: {err}", file=sys.stderr)
        return 1
    except KeyboardInterrupt:
        return 130
    except Exception as err:  # rclpy's shutdown on SIGINT, without importing rclpy early
        if type(err).__name__ == "ExternalShutdownException":
            return 130
        raise


if __name__ == "__main__":
    sys.exit(main())
