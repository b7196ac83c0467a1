"""The ROS 2 shell of the non-contact compliance controller.

Run: ``ros2 run april_control compliance_controller --ros-args -p use_sim_time:=true``
(here: ``april run april_control compliance_controller ...``). The law is in
april_control.compliance; this node pairs the ranges by stamp, applies it, publishes.
"""

import sys

import numpy as np
from geometry_msgs.msg import TwistStamped
from rclpy.node import Node
from sensor_msgs.msg import Range
from std_msgs.msg import Header

from april_control import compliance as law
from april_description import names
from april_description.cell import load_cell
from april_interfaces.msg import ComplianceStatus
from april_interfaces.srv import SetCompliance
from april_ros import messages
from april_ros import parameters as params
from april_ros.run_node import run


class ComplianceControllerNode(Node):
    """The damping control of Fig. 2: ``dXc' = C (d_s - d_c)`` each sample.

    Parameters (read-only; ``ros2 param describe`` explains each)
        cell_file (string): the cell (sensor names and ranges); empty for the packaged one.
        max_linear_correction (double, m/s), max_angular_correction (double, rad/s): the
            norms corrections are saturated to.
        max_sample_age (double, s): a sample older than this on the node's clock gives a
            zero correction (STALE).
        use_sim_time (bool): true with the simulator.

    Subscribed topics
        /april/range/{rf,lf,rc,lc,re,le} (sensor_msgs/Range): paired by stamp into samples.

    Published topics
        /april/twist_correction (geometry_msgs/TwistStamped): one per sample, frame
            ``tool``, stamped with the sample's stamp (zero while disabled or when the data
            are bad).
        /april/compliance_status (april_interfaces/ComplianceStatus): one per sample, and
            STALE when no complete sample came for max_sample_age.

    Services
        /april/set_compliance (april_interfaces/SetCompliance): enable, sensors, C,
            setpoints; a bad request is refused naming the field, and the configuration in
            force stays.
    """

    def __init__(self, **kwargs):
        super().__init__(names.CONTROLLER_NODE, **kwargs)
        p = self._declare_parameters()
        self.cell = load_cell(p["cell_file"] or None)
        self.ranges = law.sensor_ranges(self.cell)
        self.limits = law.Limits(p["max_linear_correction"], p["max_angular_correction"])
        self.max_sample_age = p["max_sample_age"]
        self.config = law.DISABLED_CONFIG
        self.assembler = law.SampleAssembler(())
        self.samples = 0
        self.zeroed = 0
        self.last_sample_time = None
        self.correction_pub = self.create_publisher(TwistStamped, names.TWIST_CORRECTION, 10)
        self.status_pub = self.create_publisher(ComplianceStatus, names.COMPLIANCE_STATUS, 10)
        for name in self.cell.sensors:
            self.create_subscription(Range, names.range_topic(name),
                                     lambda msg, name=name: self._on_range(name, msg), 10)
        self.create_service(SetCompliance, names.SET_COMPLIANCE, self._on_set_compliance)
        self.create_timer(self.max_sample_age, self._watchdog)

    def _declare_parameters(self) -> dict:
        return params.declare(self, {
            "cell_file": ("", params.plain(params.STRING, "Cell file (sensor names and "
                                                          "ranges); empty: april_description's "
                                                          "config/cell.yaml")),
            "max_linear_correction": (0.05, params.double(
                1e-4, 1.0, "Largest linear correction, m/s (norm)")),
            "max_angular_correction": (0.5, params.double(
                1e-4, 10.0, "Largest angular correction, rad/s (norm)")),
            "max_sample_age": (0.05, params.double(
                1e-3, 10.0, "A sample older than this gives a zero correction, s")),
        })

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
        last = self.assembler.last
        self.config = config
        self.assembler = law.SampleAssembler(config.sensors)
        self.assembler.last = last

    # -- samples -----------------------------------------------------------------------------
    def _on_range(self, sensor: str, msg: Range) -> None:
        for sample in self.assembler.add(sensor, messages.nanoseconds(msg.header.stamp),
                                         msg.range):
            self._handle(sample)

    def _handle(self, sample: law.Sample) -> None:
        self.samples += 1
        now = self.get_clock().now().nanoseconds
        age = (now - sample.stamp) * 1e-9
        if sample.missing:
            result = law.Correction(np.zeros(6), law.MISSING_READING,
                                    f"no reading of {', '.join(sample.missing)} for this "
                                    "sample: zero correction",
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
        self.last_sample_time = now
        header = Header(frame_id=names.TOOL_FRAME,
                        stamp=messages.time_from_nanoseconds(sample.stamp))
        twist = messages.twist_msg(result.twist)
        self.correction_pub.publish(TwistStamped(header=header, twist=twist))
        self.status_pub.publish(ComplianceStatus(
            header=header, state=result.outcome, detail=result.detail,
            sensors=list(self.config.sensors), errors=[float(e) for e in result.errors],
            correction=twist, samples=self.samples, zeroed=self.zeroed))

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
