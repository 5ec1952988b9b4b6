"""The project's MJCF model of AMBER-3M, built with PyMJCF (``dm_control.mjcf``), and its
MuJoCo indices.

The model is planar: the torso carries a floating base in the sagittal plane (slide
``x``, slide ``z``, hinge ``pitch`` about ``+y``), two legs of thigh and shank hang from
the hip, and each shank ends in a small sphere (the point foot). Only the feet are meant
to touch the ground; every other link also collides with the floor so that a fall shows
up as a contact. Links do not collide with each other (the legs share the plane).

``qpos = [x, z, pitch, left_hip, left_knee, right_hip, right_knee]`` (``qvel`` the same),
hinge angles in the paper's convention (see :mod:`robots.amber.constants`). The torso
frame sits at the hip; ``x, z`` is the hip position in the world [m] (the floor is ``z = 0``;
a foot touches it when its sphere centre is ``foot_radius`` high).

:func:`build_model` builds the :class:`dm_control.mjcf.RootElement` from
:class:`AmberParameters`:

* ``worldbody``: a directional light, the ground (added by a :mod:`robots.arenas` arena,
  flat by default; the robot does not build it), and ``torso`` (camera ``side``, joints
  ``x z pitch``, site ``hip``) with one leg per side built by the same function:
  ``{leg}_thigh`` (hinge ``{leg}_hip``) > ``{leg}_shank`` (hinge ``{leg}_knee``, geoms
  ``{leg}_shank`` and ``{leg}_foot``, site ``{leg}_foot``); the legs sit 7 cm either side
  of the plane along the hinge axis, for the picture only;
* default classes: the top level sets the contact softness every geom shares, the ground's
  included (``condim 3``, ``solref 0.002 1``, ``solimp 0.95 0.99 0.001``) and joints without
  armature or damping; class ``collision`` (every robot geom) collides with the ground only
  (``contype 2``, ``conaffinity 1``, the foot-ground friction); class ``visual`` is for
  geoms that only show (``contype = conaffinity = 0``, group 1; none in this model);
* assets: the ground's checker material ``grid`` and the ``sky`` box;
* one motor per actuated joint (``left_hip left_knee right_hip right_knee``, gear 1,
  ``ctrlrange`` the torque limit [N m]);
* keyframe ``home`` (:func:`home_pose`): standing still, torso upright, both knees bent by
  :data:`HOME_KNEE` [rad], each foot under the hip and resting on the ground at ``z = 0``
  (motor joints of compliant transmissions at their link's angle).

Numbers derived from the parameters are stored to 10 significant digits (as the MJCF file
writes them), so the model compiles the same whichever way it is exported.
:func:`build_mjcf` is its XML text; the default model is stored in
``robots/amber/data/amber.xml`` (regenerate with ``python -m robots.amber.model``) and both
MuJoCo and Pinocchio load that one file. :func:`flexible_mjcf` is the plant with compliant
transmissions (``build_model(transmission=...)``), compiled by :func:`load_plant`.
"""

from __future__ import annotations

import argparse
import math
from collections.abc import Sequence
from pathlib import Path

import mujoco
import numpy as np
from dm_control import mjcf

from robots import arenas
from robots.amber.constants import DEFAULT_PARAMETERS, LEG_NAMES, AmberParameters

__all__ = [
    "MJCF_PATH",
    "HOME_KNEE",
    "home_pose",
    "build_model",
    "build_mjcf",
    "write_mjcf",
    "load_mujoco",
    "QPOS_X",
    "QPOS_Z",
    "QPOS_PITCH",
    "HIP_QPOS",
    "KNEE_QPOS",
    "FOOT_SITES",
    "FOOT_GEOMS",
    "ACTUATED_JOINTS",
    "PlantLayout",
    "flexible_mjcf",
    "load_plant",
]

MJCF_PATH = Path(__file__).parent / "data" / "amber.xml"

QPOS_X, QPOS_Z, QPOS_PITCH = 0, 1, 2
#: qpos (= qvel) index of each leg's hip and knee, legs ordered (left, right).
HIP_QPOS = (3, 5)
KNEE_QPOS = (4, 6)
FOOT_SITES = tuple(f"{leg}_foot" for leg in LEG_NAMES)
#: The actuated joints in actuator order.
ACTUATED_JOINTS = tuple(f"{leg}_{j}" for leg in LEG_NAMES for j in ("hip", "knee"))
FOOT_GEOMS = tuple(f"{leg}_foot" for leg in LEG_NAMES)
#: Knee angle of the ``home`` keyframe [rad].
HOME_KNEE = 0.3

_LEG_Y = {"left": 0.07, "right": -0.07}  # [m] visual offset along the hinge axis only
_COLORS = {
    "torso": (0.55, 0.6, 0.7, 1),
    "left": (0.85, 0.45, 0.2, 1),
    "right": (0.25, 0.5, 0.8, 1),
    "foot": (0.15, 0.15, 0.15, 1),
}
#: Contact softness of every geom, the ground's included: MuJoCo ``solref`` (time
#: constant [s], damping ratio) and ``solimp`` (impedance range and width [m]).
_SOLREF = (0.002, 1.0)
_SOLIMP = (0.95, 0.99, 0.001)
#: Significant digits of the numbers in the model (and of the MJCF text).
_DIGITS = 10
#: The rotor body of a compliant transmission: mass [kg] and inertia [kg m^2], negligible
#: (its joint's armature carries the rotor inertia).
_ROTOR_MASS = 1e-4
_ROTOR_INERTIA = 1e-9


def _num(*values: float) -> list[float]:
    """``values`` to :data:`_DIGITS` significant digits, as the MJCF text stores them."""
    return [float(f"{v:.{_DIGITS}g}") for v in values]


def _ground_friction(p: AmberParameters) -> list[float]:
    """MuJoCo ``friction`` of the feet and the ground: sliding (the Coulomb coefficient),
    torsional [m] and rolling [m]."""
    return _num(p.friction, 0.005, 0.0001)


def build_model(
    params: AmberParameters = DEFAULT_PARAMETERS,
    *,
    arena: arenas.Arena | None = None,
    transmission: tuple[float, float] | None = None,
) -> mjcf.RootElement:
    """AMBER-3M with ``params`` as a PyMJCF model (see the module docstring for the layout).

    Args:
        params: masses, lengths, limits and the simulation step.
        arena: the ground (:mod:`robots.arenas`; default: the flat floor), with the feet's
            friction and the ``grid`` material.
        transmission: ``(stiffness [N m/rad], damping [N m s/rad])`` of compliant gear
            trains between motors and links (:func:`flexible_mjcf`); ``None``: rigid.
    """
    p = params
    root = mjcf.RootElement(model="amber3m")
    _set_compiler_and_options(root, p)
    _add_default_classes(root, p)
    _add_scene(root)
    (arena or arenas.FLAT).add_to(root, friction=_ground_friction(p), material="grid")
    torso = _add_torso(root, p)
    for leg in LEG_NAMES:
        _add_leg(torso, leg, p)
    _add_motors(root, p)
    if transmission is not None:
        _add_compliant_transmissions(root, *transmission)
    _add_home_keyframe(root, p)
    return root


def _set_compiler_and_options(root: mjcf.RootElement, p: AmberParameters) -> None:
    """Angles in radians, limits from ranges, inertias given (not from geoms); the step
    [s], the implicit-fast integrator and gravity [m/s^2]."""
    root.compiler.angle = "radian"
    root.compiler.autolimits = True
    root.compiler.inertiafromgeom = "false"
    root.option.timestep = _num(p.timestep)[0]
    root.option.integrator = "implicitfast"
    root.option.gravity = [0.0, 0.0, -9.81]


def _add_default_classes(root: mjcf.RootElement, p: AmberParameters) -> None:
    """Top level: contact softness of every geom (the ground's too) and bare joints; class
    ``collision`` for the robot's geoms, class ``visual`` for geoms that only show."""
    root.default.geom.condim = 3
    root.default.geom.solref = _SOLREF
    root.default.geom.solimp = _SOLIMP
    root.default.joint.armature = 0.0
    root.default.joint.damping = 0.0
    collision = root.default.add("default", dclass="collision")
    # contype 2 meets no geom's conaffinity (1): links never collide with each other;
    # conaffinity 1 meets the ground's contype 1
    collision.geom.contype = 2
    collision.geom.conaffinity = 1
    collision.geom.friction = _ground_friction(p)
    visual = root.default.add("default", dclass="visual")
    visual.geom.contype = 0
    visual.geom.conaffinity = 0
    visual.geom.group = 1


def _add_scene(root: mjcf.RootElement) -> None:
    """Offscreen frame size [px], the ground's checker material, the sky and the light."""
    offscreen = root.visual.get_children("global")
    offscreen.offwidth, offscreen.offheight = 640, 480
    root.asset.add(
        "texture", name="grid", type="2d", builtin="checker", width=256, height=256,
        rgb1=[0.82, 0.84, 0.86], rgb2=[0.7, 0.72, 0.75],
    )  # fmt: skip
    root.asset.add("material", name="grid", texture="grid", texrepeat=[8, 8])
    root.asset.add(
        "texture", name="sky", type="skybox", builtin="gradient", width=64, height=64,
        rgb1=[0.55, 0.7, 0.85], rgb2=[0.95, 0.95, 0.97],
    )  # fmt: skip
    root.worldbody.add("light", name="light", pos=[0, -2, 3], dir=[0, 0.6, -1], directional=True)


def _add_inertial(body: mjcf.Element, mass: float, com_z: float, inertia: float) -> None:
    """``mass`` [kg] at ``com_z`` [m] along the body's z axis, with the same principal
    inertia ``inertia`` [kg m^2] about every axis (only the pitch one acts)."""
    body.add("inertial", pos=_num(0, 0, com_z), mass=_num(mass)[0],
             diaginertia=_num(inertia, inertia, inertia))  # fmt: skip


def _add_capsule(body: mjcf.Element, name: str, radius: float, z0: float, z1: float,
                 rgba: Sequence[float]) -> None:  # fmt: skip
    """A collision capsule of ``radius`` [m] along the body's z axis from ``z0`` to ``z1``."""
    body.add("geom", name=name, dclass="collision", type="capsule", size=_num(radius),
             fromto=_num(0, 0, z0, 0, 0, z1), rgba=rgba)  # fmt: skip


def _add_torso(root: mjcf.RootElement, p: AmberParameters) -> mjcf.Element:
    """The torso: its frame at the hip, the planar floating base, the side camera."""
    torso = root.worldbody.add("body", name="torso", pos=[0, 0, 0])
    # 0.25 m below the centre of mass, looking level: the frame's centre sits near the knees,
    # so the feet and the ground they strike are in view (visual only).
    torso.add("camera", name="side", mode="trackcom", pos=[0, -2.3, -0.25],
              xyaxes=[1, 0, 0, 0, 0, 1])  # fmt: skip
    torso.add("joint", name="x", type="slide", axis=[1, 0, 0])
    torso.add("joint", name="z", type="slide", axis=[0, 0, 1])
    torso.add("joint", name="pitch", type="hinge", axis=[0, 1, 0])
    _add_inertial(torso, p.torso_mass, p.torso_com, p.torso_inertia)
    _add_capsule(torso, "torso", 0.04, 0.06, p.torso_length, _COLORS["torso"])
    torso.add("site", name="hip", pos=[0, 0, 0], size=[0.01])
    return torso


def _add_actuated_hinge(body: mjcf.Element, name: str, limits: Sequence[float],
                        p: AmberParameters) -> mjcf.Element:  # fmt: skip
    """A pitch hinge with ``limits`` [rad], the rotor inertia as armature [kg m^2] and the
    torque limit [N m]."""
    return body.add(
        "joint", name=name, type="hinge", axis=[0, 1, 0], range=_num(*limits),
        armature=_num(p.armature)[0], actuatorfrcrange=_num(-p.torque_limit, p.torque_limit),
    )  # fmt: skip


def _add_leg(torso: mjcf.Element, leg: str, p: AmberParameters) -> None:
    """One leg (``leg`` in :data:`LEG_NAMES`): thigh on the hip hinge, shank on the knee
    hinge, the point foot (sphere and site) at the shank's end."""
    rgba = _COLORS[leg]
    thigh = torso.add("body", name=f"{leg}_thigh", pos=[0, _LEG_Y[leg], 0])
    _add_actuated_hinge(thigh, f"{leg}_hip", (-p.hip_limit, p.hip_limit), p)
    _add_inertial(thigh, p.thigh_mass, -p.thigh_com, p.thigh_inertia)
    _add_capsule(thigh, f"{leg}_thigh", 0.025, -0.03, -p.thigh_length, rgba)
    shank = thigh.add("body", name=f"{leg}_shank", pos=_num(0, 0, -p.thigh_length))
    _add_actuated_hinge(shank, f"{leg}_knee", p.knee_range, p)
    _add_inertial(shank, p.shank_mass, -p.shank_com, p.shank_inertia)
    _add_capsule(shank, f"{leg}_shank", 0.012, -0.03, -(p.shank_length - 0.06), rgba)
    foot = _num(0, 0, -p.shank_length)
    shank.add("geom", name=f"{leg}_foot", dclass="collision", type="sphere",
              size=_num(p.foot_radius), pos=foot, rgba=_COLORS["foot"])  # fmt: skip
    shank.add("site", name=f"{leg}_foot", pos=foot, size=[0.005])


def _add_motors(root: mjcf.RootElement, p: AmberParameters) -> None:
    """A torque motor on each actuated joint (:data:`ACTUATED_JOINTS` order), gear 1,
    ``ctrlrange`` the torque limit [N m]."""
    for name in ACTUATED_JOINTS:
        root.actuator.add("motor", name=name, joint=name, gear=[1],
                          ctrlrange=_num(-p.torque_limit, p.torque_limit))  # fmt: skip


def _add_compliant_transmissions(root: mjcf.RootElement, stiffness: float, damping: float) -> None:
    """Split each actuated joint into a motor joint and the link joint, coupled by a spring.

    The motor joint sits on a massless rotor body in the link's parent, at the link's
    origin, on the same axis; it takes the link joint's armature and torque limit and the
    motor drives it. The fixed tendon ``q_motor - q_link`` (rest length 0) has
    ``stiffness`` [N m/rad] and ``damping`` [N m s/rad].
    """
    for name in ACTUATED_JOINTS:
        link_joint = root.find("joint", name)
        link = link_joint.parent
        rotor = link.parent.add("body", name=f"{name}_rotor", pos=link.pos)
        rotor.add("inertial", pos=[0, 0, 0], mass=_ROTOR_MASS, diaginertia=[_ROTOR_INERTIA] * 3)
        motor_joint = rotor.add(
            "joint", name=f"{name}_motor", type="hinge", axis=link_joint.axis,
            armature=link_joint.armature, actuatorfrcrange=link_joint.actuatorfrcrange,
        )  # fmt: skip
        link_joint.armature = 0.0
        link_joint.actuatorfrcrange = None
        spring = root.tendon.add(
            "fixed", name=f"{name}_transmission", stiffness=_num(stiffness)[0],
            damping=_num(damping)[0], springlength=[0, 0],
        )  # fmt: skip
        spring.add("joint", joint=motor_joint, coef=1)
        spring.add("joint", joint=link_joint, coef=-1)
        for motor in root.find_all("actuator"):
            if motor.joint in (name, link_joint):
                motor.joint = motor_joint


def home_pose(params: AmberParameters = DEFAULT_PARAMETERS) -> dict[str, float]:
    """The ``home`` keyframe by joint name: torso upright (``pitch = 0``) with the hip at
    ``x = 0``, both knees at :data:`HOME_KNEE` [rad] and both hips [rad] such that each foot
    is right under the hip; ``z`` [m] puts the foot spheres on the floor."""
    p = params
    k = HOME_KNEE
    hip = -math.atan2(p.shank_length * math.sin(k), p.thigh_length + p.shank_length * math.cos(k))
    z = p.thigh_length * math.cos(hip) + p.shank_length * math.cos(hip + k) + p.foot_radius
    pose = {"x": 0.0, "z": z, "pitch": 0.0}
    for leg in LEG_NAMES:
        pose[f"{leg}_hip"], pose[f"{leg}_knee"] = hip, k
    return pose


def _add_home_keyframe(root: mjcf.RootElement, p: AmberParameters) -> None:
    """Keyframe ``home`` (:func:`home_pose`) at rest; a motor joint takes its link's angle
    (the transmission unwound). Every joint has one coordinate, in document order."""
    pose = home_pose(p)
    joints = root.worldbody.find_all("joint")
    qpos = [pose[j.name.removesuffix("_motor")] for j in joints]
    root.keyframe.add("key", name="home", qpos=_num(*qpos))


def _mjcf_text(root: mjcf.RootElement) -> str:
    """The XML of a model from :func:`build_model`, numbers to :data:`_DIGITS` digits."""
    return root.to_xml_string(precision=_DIGITS)


def build_mjcf(params: AmberParameters = DEFAULT_PARAMETERS) -> str:
    """MJCF text of AMBER-3M with ``params`` (:func:`build_model` on the flat floor)."""
    return _mjcf_text(build_model(params))


def flexible_mjcf(
    stiffness: float, damping: float, params: AmberParameters = DEFAULT_PARAMETERS
) -> str:
    """The plant with compliant transmissions: MJCF text.

    Each actuated joint becomes two: a motor joint (a massless rotor body on the same axis
    in the same parent link, carrying the reflected rotor inertia as its armature, driven
    by the actuator) and the link joint (no armature), coupled by a fixed tendon
    ``q_motor - q_link`` with ``stiffness`` [N m/rad] and ``damping`` [N m s/rad]: the
    torsional compliance of the gear train. The link coordinates keep their names; their
    ``qpos`` indices move (:class:`PlantLayout`).
    """
    return _mjcf_text(build_model(params, transmission=(stiffness, damping)))


class PlantLayout:
    """Where the link coordinates ``[x, z, pitch, hips and knees]`` (7,) sit in a plant's
    ``qpos``/``qvel``, and the motor coordinates (4,) when the transmissions are compliant.

    Attributes:
        link_q, link_v: qpos / dof index of each link coordinate (7,).
        motor_q, motor_v: qpos / dof index of each motor joint (4,) (the actuated links'
            own in a rigid plant).
        rigid: whether ``link_q`` is ``0..6`` and there are no motor joints.
    """

    def __init__(self, model: mujoco.MjModel):
        names = ("x", "z", "pitch", *ACTUATED_JOINTS)
        self.link_q = np.array([model.jnt_qposadr[model.joint(n).id] for n in names])
        self.link_v = np.array([model.jnt_dofadr[model.joint(n).id] for n in names])
        flexible = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_JOINT, "left_hip_motor") >= 0
        motors = [f"{j}_motor" if flexible else j for j in ACTUATED_JOINTS]
        self.motor_q = np.array([model.jnt_qposadr[model.joint(n).id] for n in motors])
        self.motor_v = np.array([model.jnt_dofadr[model.joint(n).id] for n in motors])
        self.rigid = not flexible and bool(np.array_equal(self.link_q, np.arange(7)))


def load_plant(
    stiffness: float | None = None, damping: float = 0.0, *, arena: arenas.Arena | None = None
) -> tuple[mujoco.MjModel, mujoco.MjData]:
    """The simulated robot: the package model, or with compliant transmissions when
    ``stiffness`` [N m/rad] is given (:func:`flexible_mjcf`; ``damping`` [N m s/rad]), on
    ``arena`` (:mod:`robots.arenas`; default: the flat floor of the package model)."""
    if stiffness is None and (arena is None or arena == arenas.FLAT):
        return load_mujoco()
    arena = arena or arenas.FLAT
    transmission = None if stiffness is None else (stiffness, damping)
    root = build_model(arena=arena, transmission=transmission)
    model = mujoco.MjModel.from_xml_string(_mjcf_text(root), assets=root.get_assets())
    arena.prepare(model)
    return model, mujoco.MjData(model)


def write_mjcf(path: str | Path = MJCF_PATH, params: AmberParameters = DEFAULT_PARAMETERS) -> Path:
    """Write :func:`build_mjcf` to ``path`` and return it."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(build_mjcf(params))
    return path


def load_mujoco(path: str | Path = MJCF_PATH) -> tuple[mujoco.MjModel, mujoco.MjData]:
    """MuJoCo model and data from the MJCF file."""
    model = mujoco.MjModel.from_xml_path(str(path))
    return model, mujoco.MjData(model)


def set_torque_limit(model: mujoco.MjModel, torque_limit: float | np.ndarray) -> None:
    """Change the actuator ``ctrlrange`` and joint ``actuatorfrcrange`` in place [N m]."""
    lim = np.broadcast_to(np.asarray(torque_limit, dtype=float), (model.nu,))
    model.actuator_ctrlrange[:] = np.stack([-lim, lim], axis=1)
    for i in range(model.nu):
        j = model.actuator_trnid[i, 0]
        model.jnt_actfrcrange[j] = (-lim[i], lim[i])


def main() -> None:
    parser = argparse.ArgumentParser(description="Write the AMBER-3M MJCF file.")
    parser.add_argument("--out", default=str(MJCF_PATH), help="output path")
    args = parser.parse_args()
    print(write_mjcf(args.out))


if __name__ == "__main__":
    main()
