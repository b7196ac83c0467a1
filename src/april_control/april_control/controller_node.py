"""The ROS 2 shell of the non-contact compliance controller.

Run: ``ros2 run april_control compliance_controller --ros-args -p use_sim_time:=true``
(here: ``april run april_control compliance_controller ...``). The law is in
april_control.compliance; this node takes the driver's range arrays, one a sample, applies
it, publishes.
"""

import array
import sys

import numpy as np
from geometry_msgs.msg import TwistStamped
from rclpy.node import Node
from std_msgs.msg import Header

from april_control import compliance as law
from april_control.health import controller_health
from april_description import names
from april_description.cell import load_cell
from april_description.health import Tally
from april_description.parameters import documented
from april_interfaces.msg import ComplianceStatus, RangeSample
from april_interfaces.srv import SetCompliance
from april_ros import messages
from april_ros.diagnostics import Diagnostics
from april_ros.parameters import declare_table
from april_ros.run_node import run


@documented(law.PARAMETERS)
class ComplianceControllerNode(Node):
    """The damping control of Fig. 2: ``dXc' = C (d_s - d_c)`` each sample.

    Parameters (read-only; ``ros2 param describe`` explains each), from
    april_control.compliance.PARAMETERS
{parameters}
        use_sim_time (bool): true with the simulator.

    Subscribed topics
        /april/ranges (april_interfaces/RangeSample): one sample each; a selected sensor
            with no reading in it is a MISSING_READING, a message stamped no later than the
            last is dropped.

    Published topics
        /april/twist_correction (geometry_msgs/TwistStamped): one per sample, frame
            ``tool``, stamped with the sample's stamp (zero while disabled or when the data
            are bad).
        /april/compliance_status (april_interfaces/ComplianceStatus): one per sample, and
            STALE when no complete sample came for max_sample_age.
        /diagnostics (diagnostic_msgs/DiagnosticArray): once a second of wall time, the
            controller's health (april_control.health: its rate, zeroed and saturated
            samples, the sensors in use; docs/diagnostics.md).

    Services
        /april/set_compliance (april_interfaces/SetCompliance): enable, sensors, C,
            setpoints; a bad request is refused naming the field, and the configuration in
            force stays.
    """

    def __init__(self, **kwargs):
        super().__init__(names.CONTROLLER_NODE, **kwargs)
        p = declare_table(self, law.PARAMETERS)
        self.cell = load_cell(p["cell_file"] or None)
        self.ranges = law.sensor_ranges(self.cell)
        self.limits = law.Limits(p["max_linear_correction"], p["max_angular_correction"])
        self.max_sample_age = p["max_sample_age"]
        self.config = law.DISABLED_CONFIG
        self.order = law.SampleOrder()
        self._correction = TwistStamped(header=Header(frame_id=names.TOOL_FRAME))
        self._status = ComplianceStatus(header=self._correction.header,
                                        correction=self._correction.twist)
        self.samples = 0
        self.zeroed = 0
        self.last_sample_time = None
        self.correction_pub = self.create_publisher(TwistStamped, names.TWIST_CORRECTION, 10)
        self.status_pub = self.create_publisher(ComplianceStatus, names.COMPLIANCE_STATUS, 10)
        self.create_subscription(RangeSample, names.RANGES, self._on_ranges, 10)
        self.create_service(SetCompliance, names.SET_COMPLIANCE, self._on_set_compliance)
        self.create_timer(self.max_sample_age, self._watchdog)
        self._tally = Tally(*law.OUTCOME_NAMES)
        self.diagnostics = Diagnostics(self, "compliance controller", self._health)

    def _health(self, elapsed: float):
        return controller_health(self._tally.report(), elapsed,
                                 enabled=self.config.enabled, sensors=self.config.sensors,
                                 samples=self.samples, zeroed=self.zeroed)

    # -- configuration ----------------------------------------------------------------------
    def _on_set_compliance(self, request, response):
        try:
            config = law.make_config(request.enable, list(request.sensors),
                                     list(request.gain_matrix), list(request.setpoints),
                                     self.ranges)
        except ValueError as error:
            response.success = False
            response.message = f"refused, configuration unchanged: {error}"
            self.get_logger().error(response.message)
            return response
        self.configure(config)
        response.success, response.message = True, config.describe()
        self.get_logger().info(response.message)
        return response

    def configure(self, config: law.ComplianceConfig) -> None:
        """Put ``config`` in force from the next sample on."""
        self.config = config

    # -- samples -----------------------------------------------------------------------------
    def _on_ranges(self, msg: RangeSample) -> None:
        unreadable = ""
        try:
            readings = {s: r for s, (r, _) in messages.readings(msg).items()}
        except ValueError as error:             # malformed: a sample with no reading
            readings, unreadable = {}, f" ({error})"
        sample = self.order.take(messages.nanoseconds(msg.header.stamp), readings,
                                 self.config.sensors)
        if sample is not None:
            self._handle(sample, unreadable)

    def _handle(self, sample: law.Sample, unreadable: str = "") -> None:
        """Answer one sample; ``unreadable`` says why its message could not be read."""
        self.samples += 1
        now = self.get_clock().now().nanoseconds
        age = (now - sample.stamp) * 1e-9
        if sample.missing:
            result = law.Correction(np.zeros(6), law.MISSING_READING,
                                    f"no reading of {', '.join(sample.missing)} for this "
                                    f"sample{unreadable}: zero correction",
                                    np.full(len(self.config.sensors), np.nan))
        elif self.config.enabled and now > 0 and age > self.max_sample_age:
            result = law.Correction(np.zeros(6), law.STALE,
                                    f"sample {age:.3f} s old (max_sample_age "
                                    f"{self.max_sample_age:g} s): zero correction",
                                    np.full(len(self.config.sensors), np.nan))
        else:
            result = law.correction(self.config, sample.readings, self.ranges, self.limits)
        if result.outcome in (law.MISSING_READING, law.STALE, law.INVALID_READING):
            self.zeroed += 1
        self._tally.add(law.OUTCOME_NAMES[result.outcome])
        self.last_sample_time = now
        # Refilled, not made anew (rclpy serializes at publish): the status's correction
        # and header are the correction message's own.
        out, status = self._correction, self._status
        out.header.stamp = messages.time_from_nanoseconds(sample.stamp)
        messages.fill_twist(out.twist, result.twist)
        self.correction_pub.publish(out)
        status.state, status.detail = result.outcome, result.detail
        status.sensors = list(self.config.sensors)
        status.errors = array.array("d", result.errors.tolist())
        status.samples, status.zeroed = self.samples, self.zeroed
        self.status_pub.publish(status)

    def _watchdog(self) -> None:
        """STALE when the enabled law has had no complete sample for max_sample_age."""
        if not self.config.enabled:
            return
        now = self.get_clock().now().nanoseconds
        if self.last_sample_time is None:
            self.last_sample_time = now
            return
        quiet = (now - self.last_sample_time) * 1e-9
        if quiet > self.max_sample_age:
            header = Header(frame_id=names.TOOL_FRAME, stamp=self.get_clock().now().to_msg())
            self.status_pub.publish(ComplianceStatus(
                header=header, state=law.STALE,
                detail=f"no complete sample for {quiet:.3f} s: no correction",
                sensors=list(self.config.sensors), samples=self.samples,
                zeroed=self.zeroed))


def main(args=None) -> int:
    """``ros2 run april_control compliance_controller [--executor single|multi|events]``."""
    return run(ComplianceControllerNode, "compliance_controller", args)


if __name__ == "__main__":
    sys.exit(main())
