"""Cassie's numbers, as the project's model uses them.

Sources: ``shared/reference/robot-facts.md`` (gathered from public Cassie papers and
public robot descriptions). Where two sources disagree the choice is written next to
the number. Angles in the joint conventions of the public descriptions: hip pitch 0
points the thigh straight down, positive sagittal angles rotate the link forward
(counter-clockwise seen from the robot's left), so that the published standing pose
(hip pitch 0.497, knee -1.200, foot -1.597 rad, tarsus = 13 deg - knee) holds.

Choices made here (not in the facts):
    * Per-link masses: the facts give the pelvis (10.33 kg) and one leg (11.49 kg); the
      split over the links below follows the usual ratios of the public descriptions
      (heavy thigh with the hip-pitch and knee motors), rods and cranks lumped into the
      link they hang on. CoM positions and inertias are those of simple boxes along
      each link; they are a documented approximation, not measured values.
    * Springs: the stiffer set with damping (shin 2300 N m/rad, damping 4.6; heel
      2000 N m/rad, damping 4.0), not the softer 1500/1250 set.
    * The foot is actuated directly at the foot joint (the plantar rod and crank form a
      near-parallelogram); the achilles-rod closed chain is the linear equality
      ``knee + shin + tarsus - heel = 13 deg`` (see ``model.py``).
"""

from __future__ import annotations

import numpy as np

__all__ = [
    "LEGS",
    "LEG_JOINTS",
    "MOTOR_JOINTS",
    "SPRING_JOINTS",
    "GEAR",
    "MOTOR_TORQUE_LIMIT",
    "JOINT_TORQUE_LIMIT",
    "ARMATURE",
    "JOINT_RANGE_DEG",
    "STANDING",
    "TARSUS_OFFSET",
    "PELVIS_MASS",
    "LEG_MASS",
    "TOTAL_MASS",
    "STANDING_HEIGHT",
]

LEGS = ("left", "right")
#: Joints of one leg, from the pelvis, in the order of ``qpos`` [-].
LEG_JOINTS = ("hip_roll", "hip_yaw", "hip_pitch", "knee", "shin", "tarsus", "heel_spring", "foot")
#: Actuated joints of one leg (the motor order inside a leg).
MOTOR_JOINTS = ("hip_roll", "hip_yaw", "hip_pitch", "knee", "foot")
#: Passive compliant joints of one leg.
SPRING_JOINTS = ("shin", "heel_spring")

#: Gear ratio per motor joint [-].
GEAR = {"hip_roll": 25.0, "hip_yaw": 25.0, "hip_pitch": 16.0, "knee": 16.0, "foot": 50.0}
#: Motor-side torque limit [N m].
MOTOR_TORQUE_LIMIT = {"hip_roll": 4.5, "hip_yaw": 4.5, "hip_pitch": 12.2, "knee": 12.2, "foot": 0.9}
#: Joint-side torque limit = gear * motor limit [N m] (112.5, 112.5, 195.2, 195.2, 45).
JOINT_TORQUE_LIMIT = {k: GEAR[k] * MOTOR_TORQUE_LIMIT[k] for k in GEAR}
#: Reflected rotor inertia at the joint [kg m^2].
ARMATURE = {
    "hip_roll": 0.038125,
    "hip_yaw": 0.038125,
    "hip_pitch": 0.09344,
    "knee": 0.09344,
    "foot": 0.01225,
}
#: Viscous damping of the motor joints (drive friction) [N m s / rad]; a modelling choice.
MOTOR_DAMPING = 1.0
#: Spring stiffness [N m / rad] and damping [N m s / rad] (the 2300/2000 source).
SPRING_STIFFNESS = {"shin": 2300.0, "heel_spring": 2000.0}
SPRING_DAMPING = {"shin": 4.6, "heel_spring": 4.0}
#: Damping of the passive tarsus joint [N m s / rad].
TARSUS_DAMPING = 0.1
#: Armature of the tarsus and heel-spring joints [kg m^2]: the rod and spring assembly's
#: inertia seen at the joints (a choice; it keeps the stiff closure equality stable at the
#: 0.5 ms timestep, where the 0.13 kg heel-spring link alone would make it soft or unstable).
PASSIVE_ARMATURE = 0.01

#: Joint ranges of the LEFT leg [deg]; the right leg mirrors hip roll and yaw through its
#: axes, so the same numbers hold in its own joint coordinates.
JOINT_RANGE_DEG = {
    "hip_roll": (-15.0, 22.5),
    "hip_yaw": (-22.5, 22.5),
    "hip_pitch": (-50.0, 80.0),
    "knee": (-164.0, -37.0),
    "shin": (-20.0, 20.0),
    "tarsus": (50.0, 170.0),
    "heel_spring": (-20.0, 20.0),  # not in the facts: a safety stop far beyond deflection
    "foot": (-140.0, -30.0),
}

#: Rigid closed-chain offset: tarsus = TARSUS_OFFSET - knee with the springs at rest [rad].
TARSUS_OFFSET = np.deg2rad(13.0)

#: The published standing pose of one leg [rad].
STANDING = {"hip_roll": 0.0, "hip_yaw": 0.0, "hip_pitch": 0.497, "knee": -1.200, "foot": -1.597}
#: Published standing pelvis height [m].
STANDING_HEIGHT = 1.006

# --------------------------------------------------------------------------- geometry
#: Hip-roll joint in the pelvis frame, left leg [m] (right: y mirrored).
HIP_ROLL_POS = (0.021, 0.135, 0.0)
#: Hip-yaw axis 0.07 m behind the hip roll (along the roll axis) [m].
HIP_YAW_OFFSET = 0.07
#: Hip-pitch joint 0.09 m below the hip yaw [m].
HIP_PITCH_OFFSET = 0.09
#: Knee 0.12 m along the thigh [m].
THIGH_LENGTH = 0.12
#: Shin spring joint in the knee-link frame: (along, forward-perpendicular) [m].
KNEE_TO_SHIN = (0.06068, 0.04741)
#: Tarsus joint 0.43476 m along the shin [m].
SHIN_LENGTH = 0.43476
#: Foot joint in the tarsus frame: (along, perpendicular) [m].
TARSUS_TO_FOOT = (0.408, -0.04)
#: Half length of the line foot: toe and heel contact points at +-0.07 m [m].
FOOT_HALF_LENGTH = 0.07
#: Radius of the foot's contact capsule [m] (a choice).
FOOT_RADIUS = 0.01
#: Achilles and plantar rod lengths [m] (documented; the rods are not separate bodies).
ACHILLES_ROD_LENGTH = 0.5012
PLANTAR_ROD_LENGTH = 0.35012

# --------------------------------------------------------------------------- masses
PELVIS_MASS = 10.33
#: Link masses of one leg [kg]; they add up to the published 11.49 kg.
LINK_MASS = {
    "hip_roll": 1.82,
    "hip_yaw": 1.17,
    "hip_pitch": 5.66,  # thigh with the hip-pitch and knee motors, plus the achilles rod
    "knee": 0.95,  # knee link with the knee-spring lever
    "shin": 0.58,
    "tarsus": 1.03,  # tarsus with the foot crank and the plantar rod
    "heel_spring": 0.13,
    "foot": 0.15,
}
LEG_MASS = float(sum(LINK_MASS.values()))
TOTAL_MASS = PELVIS_MASS + 2.0 * LEG_MASS

#: Friction coefficient of the feet on the ground [-] (the facts ask for >= 0.6).
GROUND_FRICTION = 1.0
#: Friction coefficient the controller assumes (the paper's pyramid) [-].
CONTROL_FRICTION = 0.6
#: Simulation timestep [s].
TIMESTEP = 0.0005
#: Gravity [m/s^2].
GRAVITY = 9.81
