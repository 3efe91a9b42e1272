"""Fixed-base simulation on a stand: reference motions, PD tracking + safety torque, exact
mesh ground truth (paper §V-B, Fig. 8–9)."""

from hybrid_collision.simulation.ground_truth import GroundTruthSummary, MeshGroundTruth
from hybrid_collision.simulation.ik import FootIK, IKResult, leg_joints
from hybrid_collision.simulation.motions import MOTIONS, FootEllipse, Motion, Reference, get_motion, make_reference
from hybrid_collision.simulation.run import KD, KP, SimulationResult, SimulationSeries, simulate, tracking_mask
from hybrid_collision.simulation.stand import SOLO_ARMATURE, SOLO_TORQUE_LIMIT, Stand, StandState

__all__ = [
    "FootEllipse",
    "FootIK",
    "GroundTruthSummary",
    "IKResult",
    "KD",
    "KP",
    "MOTIONS",
    "MeshGroundTruth",
    "Motion",
    "Reference",
    "SOLO_ARMATURE",
    "SOLO_TORQUE_LIMIT",
    "SimulationResult",
    "SimulationSeries",
    "Stand",
    "StandState",
    "get_motion",
    "leg_joints",
    "make_reference",
    "simulate",
    "tracking_mask",
]
