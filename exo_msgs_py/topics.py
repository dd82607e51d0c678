"""Every topic name and message type of the exo topic contract, in one place (joint and
leg names come from :mod:`exo_core.names`).
"""

from typing import Final

from exo_core.names import BASE, COORDINATES, JOINTS, LEGS  # noqa: F401  (re-exported)

# Inputs.
IMU_PREFIX: Final = "/imu/"
JOINT_STATES_MEASURED: Final = "/joint_states/measured"
FORCEPLATE_PREFIX: Final = "/forceplate/"
MOCAP_MARKERS: Final = "/mocap/markers"

# Outputs.
JOINT_STATES: Final = "/exo/joint_states"
JOINT_STATE_ESTIMATE: Final = "/exo/joint_state_estimate"
JOINT_TORQUES: Final = "/exo/joint_torques"
GAIT_PHASE: Final = "/exo/gait_phase"
GAIT_EVENTS: Final = "/exo/gait_events"
ACTUATOR_SIZING: Final = "/exo/actuator_sizing"
DIAGNOSTICS: Final = "/diagnostics"
JOINT_TORQUE_UNCERTAINTY: Final = "/exo/joint_torque_uncertainty"
GROUND_REACTION: Final = "/exo/ground_reaction/{foot}"
"""Ground reaction of one foot about the world origin (``.format(foot="foot_r")``)."""
GROUND_REACTION_COP: Final = "/exo/ground_reaction/{foot}/cop"
"""The same load about its centre of pressure (frame ``cop_r`` / ``cop_l``)."""
GROUND_REACTION_MARKERS: Final = "/exo/ground_reaction/markers"
"""One arrow per foot (visualization_msgs/MarkerArray) for Foxglove and RViz."""
ROBOT_DESCRIPTION: Final = "/robot_description"
TF: Final = "/tf"

# Ground truth in synthetic bags, and simulated time.
TRUTH_JOINT_STATES: Final = "/truth/joint_states"
TRUTH_JOINT_TORQUES: Final = "/truth/joint_torques"
TRUTH_ESTIMATE: Final = "/truth/joint_state_estimate"
TRUTH_GAIT_PHASE: Final = "/truth/gait_phase"
CLOCK: Final = "/clock"

# Joint and segment names.
ALL_COORDINATES: Final = COORDINATES
"""Generalized coordinates of the planar model: base first, then joints."""
IMU_SEGMENTS: Final = ("pelvis", "thigh_r", "shank_r", "foot_r", "thigh_l", "shank_l", "foot_l")
"""Segments that may carry an IMU (topic ``/imu/<segment>``)."""

# Message type names (rosbags / rosbag2 spelling).
IMU_MSG: Final = "sensor_msgs/msg/Imu"
JOINT_STATE_MSG: Final = "sensor_msgs/msg/JointState"
WRENCH_MSG: Final = "geometry_msgs/msg/WrenchStamped"
POINT_MSG: Final = "geometry_msgs/msg/Point"
MARKER_SET_MSG: Final = "exo_msgs/msg/MarkerSet"
ESTIMATE_MSG: Final = "exo_msgs/msg/JointStateEstimate"
GAIT_PHASE_MSG: Final = "exo_msgs/msg/GaitPhase"
GAIT_EVENT_MSG: Final = "exo_msgs/msg/GaitEvent"
SIZING_MSG: Final = "exo_msgs/msg/ActuatorSizing"
STRING_MSG: Final = "std_msgs/msg/String"
TF_MSG: Final = "tf2_msgs/msg/TFMessage"
TRANSFORM_MSG: Final = "geometry_msgs/msg/TransformStamped"
MARKER_ARRAY_MSG: Final = "visualization_msgs/msg/MarkerArray"
MARKER_MSG: Final = "visualization_msgs/msg/Marker"
DIAGNOSTIC_ARRAY_MSG: Final = "diagnostic_msgs/msg/DiagnosticArray"
DIAGNOSTIC_STATUS_MSG: Final = "diagnostic_msgs/msg/DiagnosticStatus"
KEY_VALUE_MSG: Final = "diagnostic_msgs/msg/KeyValue"
MSG_TYPES: Final = {
    "MarkerSet": MARKER_SET_MSG,
    "JointStateEstimate": ESTIMATE_MSG,
    "GaitPhase": GAIT_PHASE_MSG,
    "GaitEvent": GAIT_EVENT_MSG,
    "ActuatorSizing": SIZING_MSG,
}


def imu(segment: str) -> str:
    """Return the IMU topic of a segment, e.g. ``imu("thigh_r") -> "/imu/thigh_r"``."""
    return f"{IMU_PREFIX}{segment}"


def forceplate_wrench(name: str) -> str:
    """Return the wrench topic of a force plate, e.g. ``"/forceplate/fp1/wrench"``."""
    return f"{FORCEPLATE_PREFIX}{name}/wrench"


def segment_of_imu_topic(topic: str) -> str | None:
    """Return the segment of an ``/imu/<segment>`` topic, or None for other topics."""
    if topic.startswith(IMU_PREFIX) and "/" not in topic[len(IMU_PREFIX) :]:
        return topic[len(IMU_PREFIX) :] or None
    return None


def forceplate_of_topic(topic: str) -> str | None:
    """Return the plate name of a ``/forceplate/<name>/wrench`` topic, or None."""
    if topic.startswith(FORCEPLATE_PREFIX) and topic.endswith("/wrench"):
        name = topic[len(FORCEPLATE_PREFIX) : -len("/wrench")]
        return name if name and "/" not in name else None
    return None
