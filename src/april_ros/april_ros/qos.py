"""The quality of service the nodes share.

``LATCHED``: a topic that holds a state (the hypotheses, the scene's answer, the ground
truth, the robot's description): transient local, depth 1, so that a subscriber that
comes late gets the last message.
"""

from rclpy.qos import DurabilityPolicy, QoSProfile

LATCHED = QoSProfile(depth=1, durability=DurabilityPolicy.TRANSIENT_LOCAL)
