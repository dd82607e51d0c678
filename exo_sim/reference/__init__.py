"""Independent reference formulations of the planar leg dynamics (no Pinocchio inside).

* :mod:`~exo_sim.reference.lagrange`: closed-form Lagrange equations of the swing leg on
  an accelerating hip and of seed 000's three-link plant model (with its simplified eq. 9);
* :mod:`~exo_sim.reference.lagrange_euler`: ``tau = D(q) q'' + h(q, q') + c(q)`` from D-H
  parameters (seeds 001, 004), exact Christoffel symbols;
* :mod:`~exo_sim.reference.newton_euler`: bottom-up Newton-Euler from the ground reaction
  (seed 002);
* :mod:`~exo_sim.reference.chain`: the shared segment parameters and planar kinematics.

They use the same :class:`~exo_dynamics.anthropometry.Subject` segments as the Pinocchio model
and agree with its RNEA to round-off (tests/exo_sim/reference).
"""

from exo_sim.reference.chain import Body, ReferenceModelError, leg_bodies, lump
from exo_sim.reference.lagrange import (
    SEED000_DH_LENGTHS,
    PlantModel,
    SwingLeg,
    plant_torques,
    plant_torques_seed_eq9,
    swing_leg_torques,
)
from exo_sim.reference.lagrange_euler import DHChain, DHLink, inverse_dynamics, standing_chain
from exo_sim.reference.newton_euler import bottom_up, leg_kinematics, leg_torques

__all__ = [
    "SEED000_DH_LENGTHS",
    "Body",
    "DHChain",
    "DHLink",
    "PlantModel",
    "ReferenceModelError",
    "SwingLeg",
    "bottom_up",
    "inverse_dynamics",
    "leg_bodies",
    "leg_kinematics",
    "leg_torques",
    "lump",
    "plant_torques",
    "plant_torques_seed_eq9",
    "standing_chain",
    "swing_leg_torques",
]
