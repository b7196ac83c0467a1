"""The names of the APRIL node graph: nodes, topics, services, actions and frames, in one
place.

docs/interfaces.md mirrors this module; every node and test reads its names from here.
"""

# Nodes: the cell's (april_bringup.cell looks for these before it starts one).
SIM_NODE = "april_cell_sim"
CONTROLLER_NODE = "april_compliance_controller"
SENSING_NODE = "april_sensing_server"
RECOGNITION_NODE = "april_recognition"
RECOGNIZE_NODE = "april_recognize_server"
CELL_NODES = (SIM_NODE, CONTROLLER_NODE, SENSING_NODE, RECOGNITION_NODE, RECOGNIZE_NODE)

# Frames (REP 103: x forward, y left, z up; m, rad).
WORLD_FRAME = "world"
BASE_FRAME = "base"
FLANGE_FRAME = "flange"
TOOL_FRAME = "tool"


def sensor_frame(sensor: str) -> str:
    """The frame of one proximity sensor (x along its beam), e.g. ``april_rf``."""
    return f"april_{sensor}"


# Topics.
JOINT_STATES = "/joint_states"
CLOCK = "/clock"
RANGE_PREFIX = "/april/range/"
RANGES = "/april/ranges"
DRIVER_STATE = "/april/driver_state"
TOOL_POSE = "/april/tool_pose"
NOMINAL_TWIST = "/april/nominal_twist"
TWIST_CORRECTION = "/april/twist_correction"
ROBOT_STATUS = "/april/robot_status"
COMPLIANCE_STATUS = "/april/compliance_status"
FOOTPRINTS = "/april/vision/footprints"
FEATURES = "/april/features"
FEATURE_POSES = "/april/feature_poses"
HYPOTHESES = "/april/hypotheses"
RECOGNITION_PRIOR = "/april/recognition/prior"
TRUE_TOOL_POSE = "/april/ground_truth/tool_pose"
TRUE_OBJECTS = "/april/ground_truth/objects"
MARKERS = "/april/markers"


def range_topic(sensor: str) -> str:
    """The sensor_msgs/Range topic of one sensor, e.g. ``/april/range/rf``."""
    return RANGE_PREFIX + sensor


# Services and actions.
SET_COMPLIANCE = "/april/set_compliance"
SIM_RESET = "/april/sim/reset"
RECOGNITION_RESET = "/april/recognition/reset"
SENSE_FEATURE = "/april/sense_feature"
RECOGNIZE = "/april/recognize"
