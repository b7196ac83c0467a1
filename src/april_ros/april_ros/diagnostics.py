"""/diagnostics for every APRIL node: its health as one diagnostic_msgs/DiagnosticStatus,
once a second of wall time.

The rule that judges a node's health is pure and lives in the node's own package
(april_description.health says how they are written); this is only its publisher.
"""

from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from rclpy.clock import Clock, ClockType
from std_msgs.msg import Header

from april_description import names
from april_description.health import ERROR, Status

#: Wall-clock period of the reports (s): diagnostic_updater's default rate, 1 Hz.
PERIOD = 1.0

#: Every status's hardware_id: the one cell they all belong to.
HARDWARE_ID = "april_puma560_cell"


def status_msg(status: Status, name: str, hardware_id: str = HARDWARE_ID) -> DiagnosticStatus:
    """``status`` as a diagnostic_msgs/DiagnosticStatus named ``name``."""
    return DiagnosticStatus(level=bytes([status.level]), name=name, message=status.message,
                            hardware_id=hardware_id,
                            values=[KeyValue(key=k, value=v) for k, v in status.values])


class Diagnostics:
    """Publishes a node's health on /diagnostics (diagnostic_msgs/DiagnosticArray, one
    status) every ``period`` s of wall time.

    The timer runs on a steady clock, not the node's: with use_sim_time a stalled
    simulator stops the node's clock, and that is when a person most wants to hear from
    it. The header is stamped with the node's clock. The status is named
    ``<node name>: <what>``, as diagnostic_updater names its tasks.

    Parameters
    ----------
    node : rclpy.node.Node
    what : str
        What the node is, in a few words (``driver``, ``compliance controller``).
    health : callable
        ``health(elapsed) -> april_description.health.Status``, ``elapsed`` the wall
        seconds since the last report. One that raises is reported as an ERROR status
        naming the exception: the node goes on, and so do its reports.
    period : float, optional
        Seconds of wall time between reports.
    """

    def __init__(self, node, what: str, health, period: float = PERIOD):
        self.node, self.health = node, health
        self.name = f"{node.get_name()}: {what}"
        self.publisher = node.create_publisher(DiagnosticArray, names.DIAGNOSTICS, 10)
        self.clock = Clock(clock_type=ClockType.STEADY_TIME)
        self._last = self.clock.now()
        self.timer = node.create_timer(period, self.publish, clock=self.clock)

    def publish(self) -> Status:
        """Judge the node's health now and publish it; the Status."""
        now = self.clock.now()
        elapsed = (now - self._last).nanoseconds * 1e-9
        self._last = now
        try:
            status = self.health(elapsed)
        except Exception as error:  # noqa: BLE001  (a rule's bug must not stop the node)
            status = Status(ERROR, f"the health rule failed: {type(error).__name__}: "
                                   f"{error}")
        self.publisher.publish(DiagnosticArray(
            header=Header(stamp=self.node.get_clock().now().to_msg()),
            status=[status_msg(status, self.name)]))
        return status
