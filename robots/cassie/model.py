"""The project's own MJCF of Cassie, built with ``dm_control.mjcf`` from ``constants.py``.

:func:`build_model` returns the robot as a PyMJCF :class:`~dm_control.mjcf.RootElement`
with the ground of an arena of :mod:`robots.arenas` (default: the flat plane);
:func:`build_mjcf` is its XML text and :func:`write_mjcf` regenerates the package data
file ``cassie.xml`` that both MuJoCo and Pinocchio load (``MJCF_PATH``).

Tree (per leg, from the floating pelvis): hip roll, hip yaw, hip pitch (thigh), knee,
shin (knee spring), tarsus (passive), heel spring, foot (toe motor). One function,
:func:`_add_leg`, builds a leg and is called for both. All body frames are aligned with
the pelvis when every joint is at 0; the sagittal joints turn about the pelvis ``-y``
axis, so a positive angle swings the link forward and the published joint conventions
hold (hip pitch 0.497, knee -1.2, foot -1.597 rad stands the pelvis at 1.006 m). The right
leg mirrors the left one: its hip roll and yaw axes point the other way, so both legs
share the same joint coordinates.

Documented simplifications:
    * **Achilles rod.** The four-bar formed by the thigh, knee link, shin, tarsus and
      achilles rod is close to a parallelogram, whence the published rigid rule
      ``tarsus = 13 deg - knee``. The model keeps the rod as a MuJoCo equality on a fixed
      tendon, ``knee + shin + tarsus - heel_spring = 13 deg``: exact for the
      parallelogram, with the shin spring and the heel spring (in series with the rod)
      free to deflect. The controller's Pinocchio model uses the same linear relation as
      a holonomic constraint.
    * **Plantar rod.** The foot motor drives the foot joint directly (gear 50).
    * **Foot.** A line foot: a capsule from heel to toe (+-0.07 m) whose depth below the
      foot joint is chosen so that the published standing pose stands the pelvis at the
      published height (the sole is level in that pose).
    * Link inertias are those of solid boxes along the links (``constants.py``).

Default classes (geoms; all massless, ``density="0"``: the masses are the inertials'):
    * ``visual`` -- drawn (group 1), never in contact;
    * ``body`` -- whole-body collision capsules/box of the pelvis, thigh, shin and tarsus
      (group 3): they touch the ground (a fall, detected by the simulator), never each
      other (``contype=1, conaffinity=0``, ``condim=3``, the ground friction);
    * ``foot`` -- the sole capsules, the same contact parameters, drawn.

Keyframe ``home``: standing in the published pose, springs at rest, soles on the floor.

Numbers enter the model with the digits the data file has always carried (6 significant
digits; the tarsus offset 9 in the equality and 10 in the keyframe): the model is the one
the gait library and the benchmarks were computed with. Every element that MuJoCo or
Pinocchio report has a name (PyMJCF would otherwise write ``//unnamed_geom_3``).
"""

from __future__ import annotations

from collections.abc import Iterable
from pathlib import Path

import mujoco
import numpy as np
from dm_control import mjcf

from robots import arenas
from robots.cassie import constants as C

__all__ = [
    "MJCF_PATH",
    "build_model",
    "build_mjcf",
    "write_mjcf",
    "load_mujoco",
    "sole_geometry",
    "standing_qpos",
    "joint_name",
    "actuator_name",
]

MJCF_PATH = Path(__file__).with_name("cassie.xml")
#: Length of the tarsus's lower end left without a collision capsule [m].
TARSUS_COLLISION_GAP = 0.08
#: The IMU (a VectorNav VN-100) in the pelvis frame [m]: the position used by the public
#: Cassie simulation of Oregon State's Dynamic Robotics Laboratory (``cassie-mujoco-sim``).
IMU_POSITION = (0.03155, 0.0, -0.07996)
#: Names of the MuJoCo sensors that read the IMU site exactly (noise is added in Python:
#: ``robots.cassie.imu``), in the order of ``sensordata``.
IMU_SENSORS = ("pelvis_gyro", "pelvis_accelerometer", "pelvis_orientation")
#: Ground friction of the model (sliding, torsional, rolling), for the ground and every
#: colliding geom of the robot.
CONTACT_FRICTION = (C.GROUND_FRICTION, 0.02, 0.001)
#: Pelvis: CoM offset in the pelvis frame [m] (approximate) and the box whose inertia it
#: takes [m].
PELVIS_COM = (0.05, 0.0, 0.03)
PELVIS_INERTIA_BOX = (0.2, 0.3, 0.25)
#: Pelvis shell: half-sizes and centre of the box geom, pelvis frame [m].
PELVIS_HALF_SIZE = (0.1, 0.14, 0.08)
PELVIS_GEOM_POS = (0.03, 0.0, 0.04)
#: Sagittal joint axis (all links turn forward about the pelvis ``-y``).
SAGITTAL_AXIS = (0.0, -1.0, 0.0)
#: Radius of the sites that mark the toes and heels [m].
FOOT_SITE_SIZE = 0.005

#: The default classes by name (``visual``, ``body``, ``foot``).
_Classes = dict[str, mjcf.Element]


def joint_name(leg: str, joint: str) -> str:
    """MJCF name of a leg joint, e.g. ``left_knee``."""
    return f"{leg}_{joint}"


def actuator_name(leg: str, joint: str) -> str:
    """MJCF name of a motor, e.g. ``left_knee_motor``."""
    return f"{leg}_{joint}_motor"


def _planar(along: float, perp: float) -> np.ndarray:
    """A point of a sagittal link frame -> 3D body frame [m] (links point down at q = 0)."""
    return np.array([perp, 0.0, -along])


def _box_inertia(mass: float, sx: float, sy: float, sz: float) -> np.ndarray:
    """Diagonal inertia of a solid box of mass ``mass`` [kg] and edge lengths
    ``(sx, sy, sz)`` [m] about its centre [kg m^2]."""
    return mass / 12.0 * np.array([sy**2 + sz**2, sx**2 + sz**2, sx**2 + sy**2])


def _standing_foot_depth() -> float:
    """Depth of the foot joint below the hip roll in the standing pose [m]."""
    hp, kn = C.STANDING["hip_pitch"], C.STANDING["knee"]
    ta = C.TARSUS_OFFSET - kn

    # Planar chain in (forward X, up Z); a link at cumulative angle a points along
    # (sin a, -cos a) and its perpendicular along (cos a, sin a).
    def step(p, a, along, perp):
        return (
            p + along * np.array([np.sin(a), -np.cos(a)]) + perp * np.array([np.cos(a), np.sin(a)])
        )

    p = np.zeros(2)
    p = step(p, hp, C.THIGH_LENGTH, 0.0)
    p = step(p, hp + kn, *C.KNEE_TO_SHIN)
    p = step(p, hp + kn, C.SHIN_LENGTH, 0.0)
    p = step(p, hp + kn + ta, *C.TARSUS_TO_FOOT)
    return C.HIP_PITCH_OFFSET - p[1]


def sole_geometry() -> dict[str, np.ndarray]:
    """Toe, heel and sole-centre points in the foot-joint frame [m], shape ``(3,)`` each,
    with the sole's ``forward`` and ``down`` unit vectors.

    The sole is level in the standing pose and lies under the foot joint.
    """
    phi = C.STANDING["hip_pitch"] + C.TARSUS_OFFSET + C.STANDING["foot"]
    forward = np.array([np.cos(phi), 0.0, -np.sin(phi)])
    down = np.array([-np.sin(phi), 0.0, -np.cos(phi)])
    depth = C.STANDING_HEIGHT - _standing_foot_depth() - C.FOOT_RADIUS
    centre = depth * down
    return {
        "centre": centre,
        "toe": centre + C.FOOT_HALF_LENGTH * forward,
        "heel": centre - C.FOOT_HALF_LENGTH * forward,
        "forward": forward,
        "down": down,
    }


def _home_qpos() -> np.ndarray:
    """``qpos (23,)`` of the ``home`` keyframe: the published standing pose.

    Joint coordinates follow the kinematic tree: pelvis (7), then each leg's
    ``constants.LEG_JOINTS`` (8), left leg first.
    """
    leg = [
        C.STANDING.get(j, 0.0) if j != "tarsus" else C.TARSUS_OFFSET - C.STANDING["knee"]
        for j in C.LEG_JOINTS
    ]
    return np.concatenate([[0.0, 0.0, C.STANDING_HEIGHT, 1.0, 0.0, 0.0, 0.0], leg, leg])


# ---------------------------------------------------------------------------------------
# PyMJCF building blocks


def _digits(values: float | Iterable[float], significant: int = 6) -> float | list[float]:
    """``values`` rounded to ``significant`` digits (a number, or a list for a sequence):
    the digits the data file has always carried."""
    if np.ndim(values) == 0:
        return float(f"{float(values):.{significant}g}")
    return [float(f"{float(x):.{significant}g}") for x in np.ravel(values)]


def _add_default_classes(root: mjcf.RootElement) -> _Classes:
    """The geom classes ``visual``, ``body`` and ``foot`` (see the module docstring)."""
    friction = _digits(CONTACT_FRICTION)
    contact = {"contype": 1, "conaffinity": 0, "condim": 3, "friction": friction}
    geom_defaults = {
        "visual": {"contype": 0, "conaffinity": 0, "group": 1, "rgba": [0.55, 0.55, 0.6, 1]},
        # whole-body contact: pelvis and legs touch the floor (a fall), never each other
        "body": {**contact, "group": 3, "rgba": [0.9, 0.3, 0.3, 0.3]},
        "foot": {**contact, "rgba": [0.2, 0.2, 0.25, 1]},
    }
    classes = {}
    for name, geom in geom_defaults.items():
        classes[name] = root.default.add("default", dclass=name)
        classes[name].geom.set_attributes(density=0, **geom)
    return classes


def _add_grid_material(root: mjcf.RootElement) -> None:
    """A checker texture and the material ``grid`` that the ground uses."""
    root.asset.add(
        "texture",
        name="grid",
        type="2d",
        builtin="checker",
        rgb1=[0.8, 0.8, 0.8],
        rgb2=[0.6, 0.6, 0.6],
        width=512,
        height=512,
    )
    root.asset.add("material", name="grid", texture="grid", texrepeat=[8, 8], reflectance=0)


def _add_body(
    parent: mjcf.Element, name: str, *, pos, mass: float, com, box: tuple[float, float, float]
) -> mjcf.Element:
    """A body at ``pos`` in ``parent`` [m] with mass ``mass`` [kg] at ``com`` [m] and the
    inertia of a solid box of edges ``box`` [m]."""
    body = parent.add("body", name=name, pos=_digits(pos))
    body.add(
        "inertial",
        pos=_digits(com),
        mass=_digits(mass),
        diaginertia=_digits(_box_inertia(mass, *box)),
    )
    return body


def _joint_dynamics(joint: str) -> dict[str, float]:
    """Armature [kg m^2], damping [N m s/rad] and stiffness [N m/rad] of a leg joint."""
    if joint in C.MOTOR_JOINTS:
        return {"armature": C.ARMATURE[joint], "damping": C.MOTOR_DAMPING}
    if joint == "tarsus":
        return {"damping": C.TARSUS_DAMPING, "armature": C.PASSIVE_ARMATURE}
    springs = {"stiffness": C.SPRING_STIFFNESS[joint], "damping": C.SPRING_DAMPING[joint]}
    if joint == "heel_spring":
        springs["armature"] = C.PASSIVE_ARMATURE
    return springs


def _add_hinge(body: mjcf.Element, leg: str, joint: str, axis=SAGITTAL_AXIS) -> None:
    """The hinge of ``joint`` in ``body``: its range [deg] and dynamics from constants."""
    body.add(
        "joint",
        name=joint_name(leg, joint),
        type="hinge",
        axis=list(axis),
        limited="true",
        range=_digits(C.JOINT_RANGE_DEG[joint]),
        **_joint_dynamics(joint),
    )


def _add_link(parent: mjcf.Element, leg: str, joint: str, *, pos, com, box, axis=SAGITTAL_AXIS):
    """The body of a leg link (named after its joint) with its hinge; mass from
    ``constants.LINK_MASS``, CoM ``com`` [m], inertia of a box of edges ``box`` [m]."""
    body = _add_body(
        parent, joint_name(leg, joint), pos=pos, mass=C.LINK_MASS[joint], com=com, box=box
    )
    _add_hinge(body, leg, joint, axis)
    return body


def _add_capsule(
    body: mjcf.Element, name: str, dclass: mjcf.Element, end, radius: float, start=(0, 0, 0)
) -> None:
    """A capsule geom of class ``dclass`` from ``start`` to ``end`` [m], radius [m]."""
    fromto = _digits(np.concatenate([start, end]))
    body.add("geom", name=name, dclass=dclass, type="capsule", fromto=fromto, size=[radius])


# ---------------------------------------------------------------------------------------
# The robot


def _add_pelvis(worldbody: mjcf.Element, classes: _Classes) -> mjcf.Element:
    """The floating pelvis at the standing height, with its shell, IMU site and camera."""
    pelvis = _add_body(
        worldbody,
        "pelvis",
        pos=(0.0, 0.0, C.STANDING_HEIGHT),
        mass=C.PELVIS_MASS,
        com=PELVIS_COM,
        box=PELVIS_INERTIA_BOX,
    )
    pelvis.add("freejoint", name="pelvis")
    shell = {"type": "box", "size": list(PELVIS_HALF_SIZE), "pos": list(PELVIS_GEOM_POS)}
    pelvis.add("geom", name="pelvis_visual", dclass=classes["visual"], **shell)
    pelvis.add("geom", name="pelvis_collision", dclass=classes["body"], **shell)
    pelvis.add("site", name="imu", pos=_digits(IMU_POSITION), size=[0.01])
    # Ahead of the robot on its right, 2.5 m away, aimed 0.35 m below the centre of mass:
    # the whole robot fills the frame, both legs apart (visual only).
    pelvis.add(
        "camera",
        name="track",
        mode="trackcom",
        pos=[1.1, -2.3, -0.05],
        xyaxes=[0.9021, 0.4315, 0, -0.0504, 0.1054, 0.9931],
        fovy=40,
    )
    return pelvis


def _add_hip(pelvis: mjcf.Element, leg: str, classes: _Classes) -> mjcf.Element:
    """Hip roll, hip yaw and hip pitch (the thigh) of ``leg``; returns the thigh body.

    The right leg's hip roll and yaw axes point the other way (the mirror image).
    """
    side = 1.0 if leg == "left" else -1.0
    visual = classes["visual"]
    hip_yaw_pos = (-C.HIP_YAW_OFFSET, 0.0, 0.0)
    hip_pitch_pos = (0.0, 0.0, -C.HIP_PITCH_OFFSET)
    knee_pos = _planar(C.THIGH_LENGTH, 0.0)
    roll = _add_link(
        pelvis,
        leg,
        "hip_roll",
        pos=np.multiply(C.HIP_ROLL_POS, (1.0, side, 1.0)),
        com=(-0.03, 0.0, -0.02),
        box=(0.12, 0.08, 0.08),
        axis=(side, 0, 0),
    )
    _add_capsule(roll, f"{leg}_hip_roll_visual", visual, hip_yaw_pos, 0.04)
    yaw = _add_link(
        roll,
        leg,
        "hip_yaw",
        pos=hip_yaw_pos,
        com=(0.0, 0.0, -0.045),
        box=(0.07, 0.07, 0.09),
        axis=(0, 0, side),
    )
    _add_capsule(yaw, f"{leg}_hip_yaw_visual", visual, hip_pitch_pos, 0.035)
    thigh = _add_link(
        yaw, leg, "hip_pitch", pos=hip_pitch_pos, com=_planar(0.06, 0.0), box=(0.12, 0.12, 0.2)
    )
    _add_capsule(thigh, f"{leg}_thigh_visual", visual, knee_pos, 0.05)
    _add_capsule(thigh, f"{leg}_thigh_collision", classes["body"], knee_pos, 0.06)
    return thigh


def _add_knee_and_shin(thigh: mjcf.Element, leg: str, classes: _Classes) -> mjcf.Element:
    """The knee link and the shin (behind the knee spring) of ``leg``; returns the shin."""
    shin_pos = _planar(*C.KNEE_TO_SHIN)
    tarsus_pos = _planar(C.SHIN_LENGTH, 0.0)
    knee = _add_link(
        thigh,
        leg,
        "knee",
        pos=_planar(C.THIGH_LENGTH, 0.0),
        com=_planar(0.04, 0.03),
        box=(0.05, 0.05, 0.1),
    )
    _add_capsule(knee, f"{leg}_knee_visual", classes["visual"], shin_pos, 0.02)
    shin = _add_link(knee, leg, "shin", pos=shin_pos, com=_planar(0.2, 0.0), box=(0.04, 0.04, 0.43))
    _add_capsule(shin, f"{leg}_shin_visual", classes["visual"], tarsus_pos, 0.02)
    _add_capsule(shin, f"{leg}_shin_collision", classes["body"], tarsus_pos, 0.03)
    return shin


def _add_tarsus_and_foot(shin: mjcf.Element, leg: str, classes: _Classes) -> None:
    """The tarsus of ``leg`` with the heel spring and the foot (sole capsule, toe and heel
    sites) hanging on it."""
    foot_pos = _planar(*C.TARSUS_TO_FOOT)
    # the tarsus collides along all but its last TARSUS_COLLISION_GAP (the foot's own
    # capsule covers the ankle: a walking foot never lets the tarsus touch the floor)
    collision_end = foot_pos * (1.0 - TARSUS_COLLISION_GAP / np.linalg.norm(foot_pos))
    tarsus = _add_link(
        shin,
        leg,
        "tarsus",
        pos=_planar(C.SHIN_LENGTH, 0.0),
        com=_planar(0.15, 0.0),
        box=(0.04, 0.04, 0.41),
    )
    _add_capsule(tarsus, f"{leg}_tarsus_visual", classes["visual"], foot_pos, 0.018)
    _add_capsule(tarsus, f"{leg}_tarsus_collision", classes["body"], collision_end, 0.025)
    _add_link(
        tarsus,
        leg,
        "heel_spring",
        pos=_planar(-0.01, -0.03),
        com=_planar(0.05, 0.0),
        box=(0.02, 0.02, 0.1),
    )
    sole = sole_geometry()
    foot = _add_link(
        tarsus, leg, "foot", pos=foot_pos, com=sole["centre"] * 0.6, box=(0.14, 0.03, 0.03)
    )
    _add_capsule(
        foot, f"{leg}_foot_sole", classes["foot"], sole["toe"], C.FOOT_RADIUS, start=sole["heel"]
    )
    for point in ("toe", "heel"):
        foot.add("site", name=f"{leg}_{point}", pos=_digits(sole[point]), size=[FOOT_SITE_SIZE])


def _add_leg(pelvis: mjcf.Element, leg: str, classes: _Classes) -> None:
    """One leg (``"left"`` or ``"right"``, the mirror image) on the pelvis."""
    thigh = _add_hip(pelvis, leg, classes)
    shin = _add_knee_and_shin(thigh, leg, classes)
    _add_tarsus_and_foot(shin, leg, classes)


def _add_achilles_rod(root: mjcf.RootElement, leg: str) -> None:
    """The fixed tendon ``knee + shin + tarsus - heel_spring`` of ``leg`` and the equality
    holding it at ``TARSUS_OFFSET`` [rad] (the achilles rod)."""
    tendon = root.tendon.add("fixed", name=f"{leg}_achilles")
    for joint, coef in (("knee", 1), ("shin", 1), ("tarsus", 1), ("heel_spring", -1)):
        tendon.add("joint", joint=joint_name(leg, joint), coef=coef)
    root.equality.add(
        "tendon",
        name=f"{leg}_achilles_rod",
        tendon1=tendon,
        polycoef=[_digits(C.TARSUS_OFFSET, 9), 0, 0, 0, 0],
        solref=[0.004, 1],
        solimp=[0.99, 0.995, 0.001],
    )


def _add_motors(root: mjcf.RootElement, leg: str) -> None:
    """The motors of ``leg``: gear and rotor torque limits [N m] from constants."""
    for joint in C.MOTOR_JOINTS:
        limit = C.MOTOR_TORQUE_LIMIT[joint]
        root.actuator.add(
            "motor",
            name=actuator_name(leg, joint),
            joint=joint_name(leg, joint),
            gear=[_digits(C.GEAR[joint])],
            ctrllimited="true",
            ctrlrange=_digits((-limit, limit)),
        )


def _add_imu_sensors(root: mjcf.RootElement) -> None:
    """Gyro [rad/s], accelerometer [m/s^2] and orientation of the ``imu`` site."""
    gyro, accelerometer, orientation = IMU_SENSORS
    root.sensor.add("gyro", name=gyro, site="imu")
    root.sensor.add("accelerometer", name=accelerometer, site="imu")
    root.sensor.add("framequat", name=orientation, objtype="site", objname="imu")


#: Each leg's colour (visual geoms only): a person tells stance from swing at a glance.
LEG_COLORS = {"left": [0.85, 0.45, 0.2, 1], "right": [0.25, 0.5, 0.8, 1]}


def _colour_legs(root: mjcf.RootElement) -> None:
    """The visual geoms of each leg in :data:`LEG_COLORS`, and a sky (visual only)."""
    for geom in root.find_all("geom"):
        name = geom.name or ""
        for leg, rgba in LEG_COLORS.items():
            if name.startswith(f"{leg}_") and name.endswith("_visual"):
                geom.rgba = rgba
    root.asset.add(
        "texture", name="sky", type="skybox", builtin="gradient", width=64, height=64,
        rgb1=[0.55, 0.7, 0.85], rgb2=[0.95, 0.95, 0.97],
    )  # fmt: skip


def build_model(*, arena: arenas.Arena | None = None) -> mjcf.RootElement:
    """Cassie on the ground of ``arena`` (default :data:`robots.arenas.FLAT`), as PyMJCF.

    Returns a fresh :class:`dm_control.mjcf.RootElement` (model ``cassie_gains_gym``):
    options (timestep [s], gravity [m/s^2]), default classes, the grid material, a light,
    the ground, the robot, the achilles rods, the motors, the IMU sensors and the ``home``
    keyframe.
    """
    root = mjcf.RootElement(model="cassie_gains_gym")
    root.compiler.angle = "degree"
    root.compiler.autolimits = True
    root.option.set_attributes(
        timestep=_digits(C.TIMESTEP),
        integrator="implicitfast",
        gravity=_digits((0.0, 0.0, -C.GRAVITY)),
    )
    getattr(root.visual, "global").set_attributes(offwidth=640, offheight=480)
    classes = _add_default_classes(root)
    _add_grid_material(root)
    root.worldbody.add("light", name="overhead", pos=[0, 0, 4], dir=[0, 0, -1], directional=True)
    (arena or arenas.FLAT).add_to(root, friction=CONTACT_FRICTION, material="grid")
    pelvis = _add_pelvis(root.worldbody, classes)
    for leg in C.LEGS:
        _add_leg(pelvis, leg, classes)
    for leg in C.LEGS:
        _add_achilles_rod(root, leg)
    for leg in C.LEGS:
        _add_motors(root, leg)
    _add_imu_sensors(root)
    _colour_legs(root)
    root.keyframe.add("key", name="home", qpos=_digits(_home_qpos(), 10))
    return root


#: Significant digits of the numbers in :func:`build_mjcf`'s text: every number of the
#: model has at most this many (see :func:`_digits`), so the text is exact.
XML_DIGITS = 10


def build_mjcf() -> str:
    """The XML text of :func:`build_model` (on the flat ground)."""
    return build_model().to_xml_string(precision=XML_DIGITS)


def write_mjcf(path: str | Path = MJCF_PATH) -> Path:
    """Write :func:`build_mjcf` to ``path`` (default: the package data file)."""
    path = Path(path)
    path.write_text(build_mjcf())
    return path


def load_mujoco() -> mujoco.MjModel:
    """The MuJoCo model of the package data file."""
    return mujoco.MjModel.from_xml_path(str(MJCF_PATH))


def standing_qpos(model: mujoco.MjModel, height: float = C.STANDING_HEIGHT) -> np.ndarray:
    """``qpos`` of the published standing pose with the pelvis at ``height`` [m]."""
    q = model.qpos0.copy()
    q[:7] = [0.0, 0.0, height, 1.0, 0.0, 0.0, 0.0]
    for leg in C.LEGS:
        for j, val in C.STANDING.items():
            q[model.jnt_qposadr[model.joint(joint_name(leg, j)).id]] = val
        tar = C.TARSUS_OFFSET - C.STANDING["knee"]
        q[model.jnt_qposadr[model.joint(joint_name(leg, "tarsus")).id]] = tar
        q[model.jnt_qposadr[model.joint(joint_name(leg, "shin")).id]] = 0.0
        q[model.jnt_qposadr[model.joint(joint_name(leg, "heel_spring")).id]] = 0.0
    return q
