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
#: The supervisor of a cell in processes (april_bringup.cell): no cell node.
SUPERVISOR_NODE = "april_cell_supervisor"

# Frames (REP 103: x forward, y left, z up; m, rad).
WORLD_FRAME = "world"
BASE_FRAME = "base"
FLANGE_FRAME = "flange"
TOOL_FRAME = "tool"


def sensor_frame(sensor: str) -> str:
    """The frame of one proximity sensor (x along its beam), e.g. ``april_rf``."""
    return f"april_{sensor}"


#: The gripper's fingers, right (the tool's -y side) then left.
FINGERS = ("right", "left")


def finger_frame(finger: str) -> str:
    """The link of one finger, e.g. ``gripper_right_finger``: the tool frame moved along y
    to the finger's inner face; its sensors' frames are its children."""
    return f"gripper_{finger}_finger"


def finger_joint(finger: str) -> str:
    """The prismatic joint of one finger, e.g. ``gripper_right_finger_joint``: its position
    is half the opening (m), the finger's distance from the tool's x-z plane."""
    return f"{finger_frame(finger)}_joint"


#: The finger joints, in the order /joint_states gives them after puma_joint_1..6.
FINGER_JOINTS = tuple(finger_joint(f) for f in FINGERS)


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
OBJECTS = "/april/objects"
DIAGNOSTICS = "/diagnostics"
ROBOT_DESCRIPTION = "/robot_description"
CELL_STOPPING = "/april/cell/stopping"


def range_topic(sensor: str) -> str:
    """The sensor_msgs/Range topic of one sensor, e.g. ``/april/range/rf``."""
    return RANGE_PREFIX + sensor


# Services and actions.
SET_COMPLIANCE = "/april/set_compliance"
SET_GRIPPER = "/april/set_gripper"
SIM_RESET = "/april/sim/reset"
RECOGNITION_RESET = "/april/recognition/reset"
SENSE_FEATURE = "/april/sense_feature"
RECOGNIZE = "/april/recognize"
RECOGNIZE_SCENE = "/april/recognize_scene"

#: A sensing goal's feedback comes at least this often (s of wall time) while it runs,
#: whatever it does or waits for: its client (the Recognize server) takes a server that
#: has been silent for SENSING_SILENCE as gone (a process killed: its DDS participant is
#: seen gone only after its lease, 20 s with Fast DDS's defaults).
SENSE_FEEDBACK_PERIOD = 0.5
SENSING_SILENCE = 3.0
