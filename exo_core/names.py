"""The names and constants every package uses: coordinates, joints, feet, legs, gravity."""

from typing import Final

GRAVITY: Final = 9.81
"""Gravitational acceleration (m/s^2): Pinocchio's default magnitude, used everywhere."""

BASE: Final = ("pelvis_x", "pelvis_z", "pelvis_tilt")
"""Planar floating-base coordinates (m, m, rad)."""
JOINTS: Final = ("hip_r", "knee_r", "ankle_r", "hip_l", "knee_l", "ankle_l")
"""Actuated sagittal joints, in the order every per-joint array uses."""
COORDINATES: Final = BASE + JOINTS
"""Generalized coordinates of the planar model: base first, then joints."""
LUMBAR: Final = "lumbar"
"""The optional trunk coordinate (rad, trunk extension positive): torso = pelvis_tilt + lumbar."""
JOINT_KINDS: Final = ("hip", "knee", "ankle")
"""The joints of one leg, proximal first."""
FEET: Final = ("foot_r", "foot_l")
"""Foot links, right then left."""
LEGS: Final = ("right", "left")
"""Leg names (GaitPhase.leg, GaitEvent.leg), right then left."""
FOOT_OF_LEG: Final = {"right": "foot_r", "left": "foot_l"}
"""The foot link of each leg."""
