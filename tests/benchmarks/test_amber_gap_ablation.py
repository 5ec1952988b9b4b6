"""The AMBER gap ablation: each variant switches off what its name says, and a tiny run."""

import pytest

from benchmarks import amber_gap_ablation as ablation
from robots.amber.hardware import IDEAL, LAB


def test_each_variant_sets_its_fields_to_the_ideal_values_and_keeps_the_rest():
    assert ablation.hardware("lab") == LAB and ablation.hardware("ideal") == IDEAL
    rigid = ablation.hardware("rigid gears")
    assert rigid.transmission_stiffness is None and rigid.transmission_damping == 0.0
    assert rigid.delay_ticks == LAB.delay_ticks and rigid.boom_mass == LAB.boom_mass
    for variant, names in ablation.VARIANTS.items():
        if variant in ("lab", "ideal"):
            continue
        hw = ablation.hardware(variant)
        for name in names:
            assert getattr(hw, name) == getattr(IDEAL, name), (variant, name)
        assert hw != LAB, variant  # every variant changes something


def test_a_tiny_ablation_pairs_every_variant_with_lab(tmp_path, capsys):
    out = tmp_path / "ablation.json"
    report = ablation.main(
        ["--starts", "2", "--duration", "0.6", "--workers", "1", "--variants", "lab",
         "rigid gears", "--json", str(out)]
    )  # fmt: skip
    lab, rigid = report["variants"]["lab"], report["variants"]["rigid gears"]
    assert lab["starts"] == rigid["starts"] == 2
    assert "saturation_minus_lab" in rigid and "saturation_minus_lab" not in lab
    assert len(report["records"]) == 4 and out.exists()
    assert "rigid gears" in capsys.readouterr().out


def test_gains_out_of_the_box_are_refused():
    with pytest.raises(SystemExit):
        ablation.main(["--gains", "1", "2", "3", "4", "5", "6"])
