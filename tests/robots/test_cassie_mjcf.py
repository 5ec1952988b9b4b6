"""Cassie's PyMJCF model (``robots.cassie.model.build_model``) against the frozen f-string
MJCF it replaced (``data/cassie_reference.xml``) and the golden episode metrics recorded
with that file (``data/cassie_golden_metrics.json``)."""

from __future__ import annotations

import json
from pathlib import Path

import mujoco
import numpy as np
import pinocchio as pin
import pytest
from dm_control import mjcf

from robots import arenas
from robots.cassie import constants as C
from robots.cassie import model as cassie_model
from robots.cassie.model import MJCF_PATH, build_mjcf, build_model

DATA = Path(__file__).with_name("data")
REFERENCE_XML = DATA / "cassie_reference.xml"
GOLDEN_METRICS = DATA / "cassie_golden_metrics.json"
#: Two compiled models are "equal" to this absolute tolerance (they are in fact bitwise).
ATOL = 1e-12


def _compile(xml: str) -> mujoco.MjModel:
    return mujoco.MjModel.from_xml_string(xml)


@pytest.fixture(scope="module")
def reference() -> mujoco.MjModel:
    return mujoco.MjModel.from_xml_path(str(REFERENCE_XML))


@pytest.fixture(scope="module", params=["build_model", "data_file"])
def new(request) -> mujoco.MjModel:
    """The new model, compiled from PyMJCF's full-precision text and from the data file."""
    if request.param == "build_model":
        return _compile(build_model().to_xml_string())
    return mujoco.MjModel.from_xml_path(str(MJCF_PATH))


def _names(m: mujoco.MjModel, objtype: mujoco.mjtObj, count: int) -> list[str]:
    return [mujoco.mj_id2name(m, objtype, i) or "" for i in range(count)]


def _close(a, b, what: str) -> None:
    a, b = np.asarray(a), np.asarray(b)
    assert a.shape == b.shape, what
    assert np.allclose(a, b, rtol=0.0, atol=ATOL), f"{what}: {a} != {b}"


def _check_named(ref, new, objtype, count: str, fields: list[str]) -> None:
    """Every named object of ``ref`` exists in ``new`` with the same ``fields``."""
    names = _names(ref, objtype, getattr(ref, count))
    assert names == _names(new, objtype, getattr(new, count))  # same order too
    for name in names:
        i, j = mujoco.mj_name2id(ref, objtype, name), mujoco.mj_name2id(new, objtype, name)
        for field in fields:
            _close(getattr(ref, field)[i], getattr(new, field)[j], f"{field}[{name}]")


def test_sizes_match(reference, new):
    for size in (
        "nq",
        "nv",
        "nu",
        "nbody",
        "njnt",
        "ngeom",
        "nsite",
        "neq",
        "ntendon",
        "nwrap",
        "nsensor",
        "nsensordata",
        "nkey",
        "nmat",
        "ncam",
        "nlight",
    ):
        assert getattr(new, size) == getattr(reference, size), size


def test_bodies_match(reference, new):
    _check_named(
        reference,
        new,
        mujoco.mjtObj.mjOBJ_BODY,
        "nbody",
        [
            "body_mass",
            "body_inertia",
            "body_pos",
            "body_quat",
            "body_ipos",
            "body_iquat",
            "body_parentid",
            "body_jntnum",
            "body_geomnum",
        ],
    )


def test_joints_and_dofs_match(reference, new):
    _check_named(
        reference,
        new,
        mujoco.mjtObj.mjOBJ_JOINT,
        "njnt",
        [
            "jnt_type",
            "jnt_range",
            "jnt_axis",
            "jnt_pos",
            "jnt_stiffness",
            "jnt_limited",
            "jnt_qposadr",
            "jnt_dofadr",
            "jnt_bodyid",
            "jnt_solref",
            "jnt_solimp",
            "jnt_margin",
        ],
    )
    for field in (
        "dof_armature",
        "dof_damping",
        "dof_frictionloss",
        "dof_bodyid",
        "dof_parentid",
        "dof_solref",
        "dof_solimp",
    ):
        _close(getattr(reference, field), getattr(new, field), field)
    _close(reference.qpos0, new.qpos0, "qpos0")
    _close(reference.qpos_spring, new.qpos_spring, "qpos_spring")


GEOM_FIELDS = [
    "geom_size",
    "geom_pos",
    "geom_quat",
    "geom_type",
    "geom_friction",
    "geom_solref",
    "geom_solimp",
    "geom_solmix",
    "geom_contype",
    "geom_conaffinity",
    "geom_condim",
    "geom_margin",
    "geom_gap",
    "geom_priority",
    "geom_group",
    "geom_matid",
    "geom_bodyid",
]


def test_geoms_match(reference, new):
    """Geoms by body and rank in the body (the reference leaves the visual geoms unnamed;
    the new model names them): same order, same fields, same names where the reference
    has one."""
    assert reference.ngeom == new.ngeom
    assert list(reference.geom_bodyid) == list(new.geom_bodyid)
    ref_names = _names(reference, mujoco.mjtObj.mjOBJ_GEOM, reference.ngeom)
    new_names = _names(new, mujoco.mjtObj.mjOBJ_GEOM, new.ngeom)
    for i, (ref_name, new_name) in enumerate(zip(ref_names, new_names, strict=True)):
        assert not ref_name or ref_name == new_name
        assert new_name and "unnamed" not in new_name
        for field in GEOM_FIELDS:
            _close(getattr(reference, field)[i], getattr(new, field)[i], f"{field}[{new_name}]")


def test_sites_cameras_and_lights_match(reference, new):
    _check_named(
        reference,
        new,
        mujoco.mjtObj.mjOBJ_SITE,
        "nsite",
        ["site_pos", "site_quat", "site_size", "site_bodyid"],
    )
    for field in (
        "cam_mode",
        "cam_bodyid",
        "light_pos",
        "light_dir",
        "light_type",
    ):
        _close(getattr(reference, field), getattr(new, field), field)


def test_actuators_match(reference, new):
    _check_named(
        reference,
        new,
        mujoco.mjtObj.mjOBJ_ACTUATOR,
        "nu",
        [
            "actuator_gear",
            "actuator_ctrlrange",
            "actuator_ctrllimited",
            "actuator_trnid",
            "actuator_trntype",
            "actuator_dyntype",
            "actuator_gaintype",
            "actuator_biastype",
            "actuator_gainprm",
            "actuator_biasprm",
            "actuator_forcerange",
        ],
    )


def test_tendons_and_equalities_match(reference, new):
    _check_named(
        reference,
        new,
        mujoco.mjtObj.mjOBJ_TENDON,
        "ntendon",
        [
            "tendon_adr",
            "tendon_num",
            "tendon_stiffness",
            "tendon_damping",
            "tendon_limited",
            "tendon_range",
            "tendon_solref_lim",
            "tendon_solimp_lim",
            "tendon_length0",
        ],
    )
    for field in ("wrap_type", "wrap_objid", "wrap_prm"):
        _close(getattr(reference, field), getattr(new, field), field)
    _check_named(
        reference,
        new,
        mujoco.mjtObj.mjOBJ_EQUALITY,
        "neq",
        ["eq_type", "eq_obj1id", "eq_obj2id", "eq_data", "eq_solref", "eq_solimp", "eq_active0"],
    )
    assert _names(new, mujoco.mjtObj.mjOBJ_EQUALITY, new.neq) == [
        f"{leg}_achilles_rod" for leg in C.LEGS
    ]


def test_sensors_match(reference, new):
    _check_named(
        reference,
        new,
        mujoco.mjtObj.mjOBJ_SENSOR,
        "nsensor",
        [
            "sensor_type",
            "sensor_objtype",
            "sensor_objid",
            "sensor_dim",
            "sensor_adr",
            "sensor_noise",
        ],
    )


def test_keyframe_and_options_match(reference, new):
    assert new.key("home").name == "home"
    _close(reference.key("home").qpos, new.key("home").qpos, "key home qpos")
    for name in dir(reference.opt):
        if name.startswith("_"):
            continue
        value = getattr(reference.opt, name)
        if isinstance(value, (int, float, np.ndarray)):
            _close(value, getattr(new.opt, name), f"opt.{name}")
    assert reference.vis.global_.offwidth == new.vis.global_.offwidth
    assert reference.vis.global_.offheight == new.vis.global_.offheight


def test_simulation_is_bitwise_the_same(reference, new):
    """A second of falling and landing from the home keyframe, every state bit-equal."""
    runs = []
    for m in (reference, new):
        d = mujoco.MjData(m)
        mujoco.mj_resetDataKeyframe(m, d, m.key("home").id)
        d.qpos[2] += 0.02
        d.ctrl[:] = 0.3 * np.sin(np.arange(m.nu))
        mujoco.mj_step(m, d, nstep=2000)
        runs.append(np.concatenate([d.qpos, d.qvel, d.sensordata]))
    assert np.array_equal(*runs)


def test_no_automatic_names_or_string_building():
    xml = build_mjcf()
    assert "unnamed" not in xml
    source = Path(cassie_model.__file__).read_text()
    assert "ElementTree" not in source and "<mujoco" not in source and "<body" not in source


def test_robot_is_independent_of_the_arena():
    """Another arena changes only the ground (the world's own geoms, all named ``floor*``):
    the robot's bodies, joints and geoms are the same."""
    flat = build_model()
    step = build_model(arena=arenas.Step(height=0.05, start=1.0, length=0.4))
    assert isinstance(step, mjcf.RootElement)
    assert [g.name for g in flat.worldbody.get_children("geom")] == ["floor"]
    ground = [g.name for g in step.worldbody.get_children("geom")]
    assert len(ground) >= 2 and all(n.startswith(arenas.GROUND_PREFIX) for n in ground)
    for kind in ("body", "joint", "geom", "site"):
        robot = [e.name for e in flat.find("body", "pelvis").find_all(kind)]
        assert robot == [e.name for e in step.find("body", "pelvis").find_all(kind)]
    m = _compile(step.to_xml_string())
    assert m.nbody == _compile(flat.to_xml_string()).nbody


def _pinocchio_pair():
    return (pin.buildModelFromMJCF(str(REFERENCE_XML)), pin.buildModelFromMJCF(str(MJCF_PATH)))


def test_pinocchio_model_is_the_same():
    ref, new = _pinocchio_pair()
    assert (ref.nq, ref.nv) == (new.nq, new.nv) == (23, 22)
    assert list(ref.names) == list(new.names)
    assert [f.name for f in ref.frames] == [f.name for f in new.frames]
    for a, b in zip(ref.inertias, new.inertias, strict=True):
        assert a.mass == b.mass
        _close(a.lever, b.lever, "lever")
        _close(a.inertia, b.inertia, "inertia")
    for a, b in zip(ref.jointPlacements, new.jointPlacements, strict=True):
        _close(a.homogeneous, b.homogeneous, "joint placement")
    for field in ("armature", "damping", "lowerPositionLimit", "upperPositionLimit"):
        _close(getattr(ref, field), getattr(new, field), field)
    rng = np.random.default_rng(3)
    for _ in range(4):
        q = pin.neutral(ref)
        q[7:] = rng.uniform(-1.0, 1.0, ref.nq - 7)
        quat = rng.standard_normal(4)
        q[3:7] = quat / np.linalg.norm(quat)
        _close(pin.crba(ref, ref.createData(), q), pin.crba(new, new.createData(), q), "M(q)")


def _episode_metrics(hardware: str) -> dict[str, float]:
    import gymnasium as gym

    import gains_gym  # noqa: F401  (registers the environments)
    from gains_gym.envs.cassie import PAPER_GAINS_IN_BOX

    env = gym.make("gains_gym/CassieGains-v0", duration=1.5, hardware=hardware)
    env.reset(seed=3)
    *_, info = env.step(PAPER_GAINS_IN_BOX)
    env.close()
    return info["metrics"]


@pytest.mark.parametrize("hardware", ["lab", "ideal"])
def test_episode_gives_the_golden_metrics(hardware):
    """The same walk as with the reference file. The model is the same to the last bit
    (the file's text is compared); the metrics guard against library drift. Rounding
    differs between CPUs (libm and BLAS kernels), and the ``lab`` walk's closed loop with
    sensor noise amplifies it: on another x86-64 machine the ``ideal`` metrics moved by
    4e-9 relative and the ``lab`` ones by up to 2.7e-3 (``yaw_drift``) in 1.5 s; on an AMD
    EPYC the ``lab`` ones moved by up to 1.5e-2 (``rms_swing_hip_roll``, a 8 mrad figure)."""
    assert MJCF_PATH.read_text() == build_mjcf()  # the environments load this file
    golden = json.loads(GOLDEN_METRICS.read_text())[hardware]
    metrics = _episode_metrics(hardware)
    assert set(golden) <= set(metrics)  # metrics added later are not part of the check
    rel = {"ideal": 1e-7, "lab": 5e-2}[hardware]
    for name, value in golden.items():
        assert float(metrics[name]) == pytest.approx(value, rel=rel, abs=1e-12), name


def test_only_the_visuals_differ_from_the_reference(reference, new):
    """The visual changes of issue 15, and nothing else visual: each leg's visual geoms in
    its own colour (the reference has them all grey), a sky (one texture more) and a
    camera that frames the robot (cam_pos/cam_quat; the reference's sits 3 m to the side,
    0.3 m up). geom_rgba, ntex, cam_pos and cam_quat are compared here instead of above."""
    from robots.cassie.model import LEG_COLORS

    assert new.ntex == reference.ntex + 1
    assert mujoco.mj_name2id(new, mujoco.mjtObj.mjOBJ_TEXTURE, "sky") >= 0
    names = _names(new, mujoco.mjtObj.mjOBJ_GEOM, new.ngeom)
    for i, name in enumerate(names):
        leg = name.split("_")[0]
        if leg in LEG_COLORS and name.endswith("_visual"):
            np.testing.assert_allclose(new.geom_rgba[i], LEG_COLORS[leg], err_msg=name)
        else:
            _close(reference.geom_rgba[i], new.geom_rgba[i], f"geom_rgba[{name}]")
    assert LEG_COLORS["left"] != LEG_COLORS["right"]
    assert new.ncam == reference.ncam == 1 and new.cam_pos[0][0] > 0  # ahead of the robot
