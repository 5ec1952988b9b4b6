"""The gap ablation: each variant switches what its name says, for both robots; tiny runs."""

import pytest

from benchmarks import gap_ablation as ablation


@pytest.mark.parametrize("robot", sorted(ablation.EFFECTS))
def test_each_variant_takes_its_fields_from_the_other_preset_and_keeps_the_rest(robot):
    from importlib import import_module

    presets = import_module(f"robots.{robot}.hardware").PRESETS
    lab, ideal = presets["lab"], presets["ideal"]
    assert ablation.hardware(robot, "lab") == lab and ablation.hardware(robot, "ideal") == ideal
    for effect, names in ablation.EFFECTS[robot].items():
        off = ablation.hardware(robot, f"lab - {effect}")
        on = ablation.hardware(robot, f"ideal + {effect}")
        for name in names:
            assert getattr(off, name) == getattr(ideal, name), (effect, name)
            assert getattr(on, name) == getattr(lab, name), (effect, name)
        assert off != lab and on != ideal, effect  # every variant changes something
        others = {f for fs in ablation.EFFECTS[robot].values() for f in fs} - set(names)
        for name in others:
            assert getattr(off, name) == getattr(lab, name), (effect, name)


def test_amber_gear_compliance_is_the_transmission_spring():
    rigid = ablation.hardware("amber", "lab - gear compliance")
    assert rigid.transmission_stiffness is None and rigid.transmission_damping == 0.0


@pytest.mark.parametrize("robot", ["amber", "cassie"])
def test_a_tiny_ablation_pairs_a_variant_with_its_base(robot, tmp_path, capsys):
    out = tmp_path / "ablation.json"
    effect = next(iter(ablation.EFFECTS[robot]))
    report = ablation.main(
        ["--robot", robot, "--starts", "2", "--duration", "0.4", "--workers", "1",
         "--variants", "lab", f"lab - {effect}", "--json", str(out)]
    )  # fmt: skip
    lab, other = report["variants"]["lab"], report["variants"][f"lab - {effect}"]
    assert lab["starts"] == other["starts"] == 2
    assert "saturation_minus_base" in other and "saturation_minus_base" not in lab
    assert len(report["records"]) == 4 and out.exists()
    assert f"lab - {effect}" in capsys.readouterr().out


def test_bad_gains_and_unknown_variants_are_refused():
    with pytest.raises(SystemExit):
        ablation.main(["--gains", "1", "2", "3", "4", "5", "6"])  # outside AMBER's box
    with pytest.raises(SystemExit):
        ablation.main(["--robot", "cassie", "--gains", "1", "2"])  # 12 gains
    with pytest.raises(SystemExit):
        ablation.main(["--variants", "lab - boom typo"])
