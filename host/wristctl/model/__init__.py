"""Double-precision wrist model: Timoshenko beam, bent-section kinematics, tendon geometry."""
from .timoshenko import Beam
from .kinematics import (
    TENDONS,
    angles_from_rotation,
    rotation_from_angles,
    tendon_length_change,
    tip_position,
    planar_tip,
)

__all__ = [
    "Beam",
    "TENDONS",
    "angles_from_rotation",
    "rotation_from_angles",
    "tendon_length_change",
    "tip_position",
    "planar_tip",
]
