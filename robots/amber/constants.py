"""Physical parameters of AMBER-3M, the planar five-link biped with point feet.

Sources: ``/work/shared/reference/robot-facts.md`` (public papers and robot descriptions).
Where sources disagree, the choice is stated next to the value:

* torso CoM offset: 0.28507 m above the hip (the other published value, 0.215 m, is not used);
* armature: the hardware's reflected rotor inertia, gear 91.4286 and rotor 5.1e-5 kg m^2,
  ``91.4286**2 * 5.1e-5 = 0.4263 kg m^2`` per actuated joint;
* torque limit: 22 N m per joint at the hardware's continuous rating (23.13 N m/A x 0.95 A);
  it is a model parameter (:attr:`AmberParameters.torque_limit`).

Coordinates follow the paper's pinned model: every link angle is measured the same way,
and each leg has a hip angle ``q_hip = theta_torso - theta_thigh`` and a knee angle
``q_knee = theta_thigh - theta_shank`` (knee bent forward is positive, ``[0, 1.5]`` rad).
In the MuJoCo model these are exactly the hinge angles about ``+y``.
"""

from __future__ import annotations

from dataclasses import dataclass, field

__all__ = ["AmberParameters", "DEFAULT_PARAMETERS", "LEG_NAMES", "GEAR_RATIO", "ROTOR_INERTIA"]

GEAR_RATIO = 91.4286  # [-] harmonic drive of each joint
ROTOR_INERTIA = 5.1e-5  # [kg m^2] motor rotor
LEG_NAMES = ("left", "right")


@dataclass(frozen=True)
class AmberParameters:
    """Masses [kg], lengths [m], inertias about the CoM (pitch axis) [kg m^2] and limits.

    Attributes:
        torso_mass, thigh_mass, shank_mass: link masses [kg].
        torso_length, thigh_length, shank_length: link lengths [m] (shank: knee to foot).
        torso_inertia, thigh_inertia, shank_inertia: pitch inertia about the link CoM [kg m^2].
        torso_com, thigh_com, shank_com: CoM distance from the link's lower joint (torso:
            above the hip; thigh: below the hip; shank: below the knee) [m].
        armature: reflected rotor inertia of each actuated joint [kg m^2].
        torque_limit: symmetric bound of every joint torque [N m].
        hip_limit: hip range ``[-hip_limit, hip_limit]`` [rad].
        knee_range: knee range [rad].
        foot_radius: radius of the point-foot sphere [m].
        friction: Coulomb friction coefficient of foot-ground contact.
        timestep: simulation step [s].
    """

    torso_mass: float = 13.0
    thigh_mass: float = 3.4261
    shank_mass: float = 0.85216
    torso_length: float = 0.4999
    thigh_length: float = 0.4064
    shank_length: float = 0.4667
    torso_inertia: float = 0.1940
    thigh_inertia: float = 0.0389
    shank_inertia: float = 0.019286
    torso_com: float = 0.28507
    thigh_com: float = 0.1494
    shank_com: float = 0.171885
    armature: float = GEAR_RATIO**2 * ROTOR_INERTIA
    torque_limit: float = 22.0
    hip_limit: float = 1.6
    knee_range: tuple[float, float] = field(default=(0.0, 1.5))
    foot_radius: float = 0.015
    friction: float = 0.6
    timestep: float = 0.0005

    @property
    def total_mass(self) -> float:
        """Robot mass [kg]."""
        return self.torso_mass + 2.0 * (self.thigh_mass + self.shank_mass)


DEFAULT_PARAMETERS = AmberParameters()
