"""AMBER-3M's PyMJCF model against the frozen ElementTree-built reference.

``tests/robots/data/amber_reference.xml`` and ``amber_flexible_reference.xml`` (transmission
stiffness 1.1e4 N m/rad, damping 13.7 N m s/rad) are the MJCF text the old builder wrote
(commit 653ed9f); ``amber_golden_metrics.json`` holds the metrics of two short episodes on
that model. The rewrite is meant to change nothing in the compiled model but add the
``home`` keyframe (and a name for the light).
"""

import json
from pathlib import Path

import gymnasium as gym
import mujoco
import numpy as np
import pinocchio as pin
import pytest

import gains_gym  # noqa: F401  (registers the environments)
from gains_gym.envs.amber import PAPER_GAINS
from robots import arenas
from robots.amber.constants import DEFAULT_PARAMETERS as P
from robots.amber.model import (
    FOOT_SITES,
    MJCF_PATH,
    build_mjcf,
    build_model,
    flexible_mjcf,
    home_pose,
    load_plant,
)

DATA = Path(__file__).parent / "data"
REFERENCE = DATA / "amber_reference.xml"
FLEXIBLE_REFERENCE = DATA / "amber_flexible_reference.xml"
GOLDEN = DATA / "amber_golden_metrics.json"
STIFFNESS, DAMPING = 1.1e4, 13.7

OBJ = mujoco.mjtObj
#: Per-name fields compared, by object type (the MuJoCo named-access attribute names).
NAMED_FIELDS = {
    OBJ.mjOBJ_BODY: "mass inertia pos quat ipos iquat subtreemass".split(),
    OBJ.mjOBJ_JOINT: "type range axis pos limited stiffness".split(),
    OBJ.mjOBJ_GEOM: (
        "type size pos quat friction solref solimp solmix contype conaffinity condim margin "
        "gap priority rgba group matid"
    ).split(),
    OBJ.mjOBJ_SITE: "pos quat size".split(),
    OBJ.mjOBJ_CAMERA: "pos quat mode".split(),
    OBJ.mjOBJ_ACTUATOR: (
        "gear ctrlrange ctrllimited forcerange forcelimited gainprm biasprm dyntype gaintype "
        "biastype trntype"
    ).split(),
    OBJ.mjOBJ_TENDON: "stiffness damping lengthspring frictionloss num".split(),
    OBJ.mjOBJ_MATERIAL: "texrepeat rgba".split(),
    OBJ.mjOBJ_TEXTURE: "type width height".split(),
}
#: Compiled-model fields that may differ: names (the light is now named) and keyframes.
NAME_OR_KEY = ("name", "names", "nnames", "nbuffer", "signature", "key_", "nkey")


def compiled(xml: str | Path) -> mujoco.MjModel:
    if isinstance(xml, Path):
        return mujoco.MjModel.from_xml_path(str(xml))
    return mujoco.MjModel.from_xml_string(xml)


def names(model: mujoco.MjModel, obj: mujoco.mjtObj) -> list[str]:
    count = {
        OBJ.mjOBJ_BODY: model.nbody, OBJ.mjOBJ_JOINT: model.njnt, OBJ.mjOBJ_GEOM: model.ngeom,
        OBJ.mjOBJ_SITE: model.nsite, OBJ.mjOBJ_CAMERA: model.ncam,
        OBJ.mjOBJ_ACTUATOR: model.nu, OBJ.mjOBJ_TENDON: model.ntendon,
        OBJ.mjOBJ_MATERIAL: model.nmat, OBJ.mjOBJ_TEXTURE: model.ntex,
    }[obj]  # fmt: skip
    return [mujoco.mj_id2name(model, obj, i) for i in range(count)]


#: Prefix of each object type's arrays in ``MjModel`` (``body_mass``, ``jnt_range``...).
PREFIX = {
    OBJ.mjOBJ_BODY: "body",
    OBJ.mjOBJ_JOINT: "jnt",
    OBJ.mjOBJ_GEOM: "geom",
    OBJ.mjOBJ_SITE: "site",
    OBJ.mjOBJ_CAMERA: "cam",
    OBJ.mjOBJ_ACTUATOR: "actuator",
    OBJ.mjOBJ_TENDON: "tendon",
    OBJ.mjOBJ_MATERIAL: "mat",
    OBJ.mjOBJ_TEXTURE: "tex",
}


def value(model: mujoco.MjModel, obj: mujoco.mjtObj, name: str, field: str) -> np.ndarray:
    """``field`` of the element ``name`` (e.g. ``geom_friction`` of geom ``name``)."""
    i = mujoco.mj_name2id(model, obj, name)
    assert i >= 0, name
    return getattr(model, f"{PREFIX[obj]}_{field}")[i]


def parent_name(model: mujoco.MjModel, obj: mujoco.mjtObj, name: str) -> str | None:
    """The body a body, joint, geom, site or camera hangs from; the joint a motor drives."""
    if obj == OBJ.mjOBJ_BODY:
        return mujoco.mj_id2name(model, OBJ.mjOBJ_BODY, int(value(model, obj, name, "parentid")))
    if obj in (OBJ.mjOBJ_JOINT, OBJ.mjOBJ_GEOM, OBJ.mjOBJ_SITE, OBJ.mjOBJ_CAMERA):
        return mujoco.mj_id2name(model, OBJ.mjOBJ_BODY, int(value(model, obj, name, "bodyid")))
    if obj == OBJ.mjOBJ_ACTUATOR:
        joint = int(value(model, obj, name, "trnid")[0])
        return mujoco.mj_id2name(model, OBJ.mjOBJ_JOINT, joint)
    return None


def joint_extras(model: mujoco.MjModel, name: str) -> dict[str, np.ndarray]:
    """A joint's torque limit and its degree of freedom's armature, damping, friction."""
    j = model.joint(name)
    dof = int(j.dofadr[0])
    return {
        "actfrcrange": model.jnt_actfrcrange[j.id],
        "actfrclimited": model.jnt_actfrclimited[j.id],
        "armature": model.dof_armature[dof],
        "damping": model.dof_damping[dof],
        "frictionloss": model.dof_frictionloss[dof],
    }


def tendon_wraps(model: mujoco.MjModel, name: str) -> list[tuple[str, float]]:
    adr = int(value(model, OBJ.mjOBJ_TENDON, name, "adr"))
    num = int(value(model, OBJ.mjOBJ_TENDON, name, "num"))
    return [
        (mujoco.mj_id2name(model, OBJ.mjOBJ_JOINT, int(model.wrap_objid[k])),
         float(model.wrap_prm[k]))
        for k in range(adr, adr + num)
    ]  # fmt: skip


def assert_same_by_name(ref: mujoco.MjModel, new: mujoco.MjModel) -> None:
    """Every named element of ``ref`` exists in ``new`` with exactly the same fields."""
    for field in ("nq", "nv", "nu", "nbody", "njnt", "ngeom", "nsite", "ncam", "nlight",
                  "ntendon", "nwrap", "nmat", "ntex", "neq"):  # fmt: skip
        assert getattr(new, field) == getattr(ref, field), field
    for attr in ("timestep", "gravity", "integrator", "cone", "impratio", "o_margin"):
        np.testing.assert_array_equal(getattr(new.opt, attr), getattr(ref.opt, attr), attr)
    for obj, fields in NAMED_FIELDS.items():
        assert sorted(names(new, obj)) == sorted(names(ref, obj)), obj
        for name in names(ref, obj):
            for f in fields:
                np.testing.assert_array_equal(
                    value(new, obj, name, f), value(ref, obj, name, f), f"{name}.{f}"
                )
            assert parent_name(new, obj, name) == parent_name(ref, obj, name), name
    for name in names(ref, OBJ.mjOBJ_JOINT):
        a, b = joint_extras(ref, name), joint_extras(new, name)
        for f in a:
            np.testing.assert_array_equal(b[f], a[f], f"{name}.{f}")
    for name in names(ref, OBJ.mjOBJ_TENDON):
        assert tendon_wraps(new, name) == tendon_wraps(ref, name), name


def differing_arrays(ref: mujoco.MjModel, new: mujoco.MjModel) -> list[str]:
    """Names of the compiled model's arrays and sizes that are not exactly equal, by id."""
    out = []
    for attr in dir(ref):
        if attr.startswith("_"):
            continue
        a, b = getattr(ref, attr), getattr(new, attr)
        if not isinstance(a, (np.ndarray, int, float)):
            continue
        if np.shape(a) != np.shape(b) or not np.array_equal(a, b):
            out.append(attr)
    return out


def unexpected(differences: list[str]) -> list[str]:
    return [d for d in differences if not d.startswith(NAME_OR_KEY)]


# (a), (b): the compiled models equal the reference ones.


@pytest.mark.parametrize(
    "reference, xml",
    [(REFERENCE, build_mjcf()), (FLEXIBLE_REFERENCE, flexible_mjcf(STIFFNESS, DAMPING))],
    ids=["rigid", "flexible"],
)
def test_compiled_model_equals_the_reference(reference, xml):
    ref, new = compiled(reference), compiled(xml)
    assert_same_by_name(ref, new)
    # by id too: nothing moved, nothing but names and the keyframe changed
    assert unexpected(differing_arrays(ref, new)) == []
    assert ref.nkey == 0 and new.nkey == 1


def test_only_names_and_keyframe_differ():
    ref, new = compiled(REFERENCE), compiled(build_mjcf())
    light_names = [mujoco.mj_id2name(m, OBJ.mjOBJ_LIGHT, 0) for m in (ref, new)]
    assert light_names == [None, "light"]
    assert mujoco.mj_id2name(new, OBJ.mjOBJ_KEY, 0) == "home"
    assert "key_qpos" in differing_arrays(ref, new)


def test_floor_contact_parameters_are_unchanged():
    ref, new = compiled(REFERENCE), compiled(build_mjcf())
    for f in ("solref", "solimp", "condim", "friction", "contype", "conaffinity", "type", "size"):
        np.testing.assert_array_equal(getattr(new.geom("floor"), f), getattr(ref.geom("floor"), f))
    np.testing.assert_array_equal(new.geom("floor").solref, [0.002, 1.0])
    np.testing.assert_array_equal(new.geom("floor").solimp[:3], [0.95, 0.99, 0.001])


def test_every_export_compiles_the_same():
    """The numbers are rounded in the model itself, so PyMJCF's default 17-digit export
    and the file's 10-digit text compile to the same arrays."""
    for root, xml in ((build_model(), build_mjcf()),
                      (build_model(transmission=(STIFFNESS, DAMPING)),
                       flexible_mjcf(STIFFNESS, DAMPING))):  # fmt: skip
        assert differing_arrays(compiled(xml), compiled(root.to_xml_string())) == []


def test_robot_geoms_use_the_collision_class_and_the_ground_the_top_level():
    root = build_model()
    robot = root.find("body", "torso").find_all("geom")
    assert robot and all(g.dclass == "collision" for g in robot)
    assert root.find("geom", "floor").dclass is None
    assert root.default.find("default", "visual").geom.contype == 0


def test_legs_are_mirror_images_but_for_y_and_colour():
    m = compiled(build_mjcf())
    for part in ("thigh", "shank"):
        left, right = m.body(f"left_{part}"), m.body(f"right_{part}")
        for f in ("mass", "inertia", "ipos", "quat"):
            np.testing.assert_array_equal(getattr(left, f), getattr(right, f))
        np.testing.assert_array_equal(left.pos * [1, -1, 1], right.pos)


def test_arena_adds_only_the_ground():
    flat, step = compiled(build_mjcf()), build_model(arena=arenas.Step(height=0.03))
    m = compiled(step.to_xml_string())
    assert m.ngeom == flat.ngeom + 1 and m.nbody == flat.nbody
    for name in names(flat, OBJ.mjOBJ_GEOM):
        np.testing.assert_array_equal(m.geom(name).size, flat.geom(name).size)
    plant, _ = load_plant(STIFFNESS, DAMPING, arena=arenas.Step(height=0.03))
    assert arenas.ground_geoms(plant) == {plant.geom("floor").id, plant.geom("floor_step").id}


# (c): the home keyframe.


@pytest.mark.parametrize(
    "xml", [build_mjcf(), flexible_mjcf(STIFFNESS, DAMPING)], ids=["rigid", "flexible"]
)
def test_home_keyframe_stands_on_the_floor_within_ranges(xml):
    m = compiled(xml)
    d = mujoco.MjData(m)
    key = m.key("home").id
    mujoco.mj_resetDataKeyframe(m, d, key)
    mujoco.mj_forward(m, d)
    pose = home_pose()
    for j in range(m.njnt):
        name = m.joint(j).name
        assert d.qpos[m.jnt_qposadr[j]] == pytest.approx(pose[name.removesuffix("_motor")])
        if m.jnt_limited[j]:
            lo, hi = m.jnt_range[j]
            assert lo < d.qpos[m.jnt_qposadr[j]] < hi, name
    for site in FOOT_SITES:
        assert d.site(site).xpos[2] == pytest.approx(P.foot_radius, abs=1e-9)
        assert abs(d.site(site).xpos[0]) < 1e-9  # under the hip
    assert np.all(d.contact.dist[: d.ncon] > -1e-3)  # no penetration beyond 1 mm
    np.testing.assert_allclose(d.ten_length, 0.0, atol=1e-12)  # transmissions unwound
    np.testing.assert_array_equal(d.qvel, 0.0)
    # it stays standing for a moment, resting on its feet only
    for _ in range(200):  # 0.1 s
        mujoco.mj_step(m, d)
    floor = m.geom("floor").id
    touching = {int(g1 if g2 == floor else g2) for g1, g2 in d.contact.geom[: d.ncon]}
    assert touching == {m.geom("left_foot").id, m.geom("right_foot").id}
    assert np.all(d.contact.dist[: d.ncon] > -3e-3)


# (d): the episode metrics of the old model.


@pytest.mark.parametrize("hardware", ["lab", "ideal"])
def test_episode_metrics_equal_the_golden_ones(hardware):
    """The compiled models are identical, so the episodes are too: 1e-9 relative only
    leaves room for a different floating-point build of the solvers."""
    golden = json.loads(GOLDEN.read_text())["episodes"][hardware]
    env = gym.make("gains_gym/AmberGains-v0", duration=2.0, hardware=hardware)
    env.reset(seed=3)
    _, _, _, _, info = env.step(np.asarray(PAPER_GAINS))
    env.close()
    metrics = {k: float(info["metrics"][k]) for k in golden}  # later metrics are not compared
    assert metrics == pytest.approx(golden, rel=1e-9, abs=1e-12)


# (e): the data file and Pinocchio.


def test_data_file_is_build_mjcf():
    assert MJCF_PATH.read_text() == build_mjcf(P)


def test_pinocchio_reads_the_same_model_as_from_the_reference():
    ref = pin.buildModelFromMJCF(str(REFERENCE))
    new = pin.buildModelFromMJCF(str(MJCF_PATH))
    assert (new.nq, new.nv, list(new.names)) == (ref.nq, ref.nv, list(ref.names))
    for i in range(ref.njoints):
        np.testing.assert_array_equal(new.inertias[i].toDynamicParameters(),
                                      ref.inertias[i].toDynamicParameters())  # fmt: skip
        np.testing.assert_array_equal(new.jointPlacements[i].homogeneous,
                                      ref.jointPlacements[i].homogeneous)  # fmt: skip
    for f in ("armature", "lowerPositionLimit", "upperPositionLimit", "effortLimit"):
        np.testing.assert_array_equal(getattr(new, f), getattr(ref, f), f)
    assert [f.name for f in new.frames] == [f.name for f in ref.frames]
    for frame in ref.frames:
        np.testing.assert_array_equal(
            new.frames[new.getFrameId(frame.name)].placement.homogeneous,
            frame.placement.homogeneous,
        )
    rd, nd = ref.createData(), new.createData()
    rng = np.random.default_rng(0)
    for _ in range(5):
        q, v = rng.uniform(-0.8, 0.8, ref.nq), rng.normal(size=ref.nv)
        np.testing.assert_allclose(pin.crba(new, nd, q), pin.crba(ref, rd, q), rtol=0, atol=1e-12)
        np.testing.assert_allclose(pin.rnea(new, nd, q, v, 0 * v), pin.rnea(ref, rd, q, v, 0 * v),
                                   rtol=0, atol=1e-12)  # fmt: skip
