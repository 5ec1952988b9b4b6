"""The AMBER gap ablation: each variant switches off what its name says, and a tiny run."""

import pytest

from benchmarks import amber_gap_ablation as ablation
from robots.amber.hardware import IDEAL, LAB


def test_each_variant_sets_its_fields_to_the_ideal_values_and_keeps_the_rest():
    assert ablation.hardware("lab") == LAB and ablation.hardware("ideal") == IDEAL
    rigid = ablation.hardware("lab - gear compliance")
    assert rigid.transmission_stiffness is None and rigid.transmission_damping == 0.0
    assert rigid.delay_ticks == LAB.delay_ticks and rigid.boom_mass == LAB.boom_mass
    geared = ablation.hardware("ideal + gear compliance")
    assert geared.transmission_stiffness == LAB.transmission_stiffness
    assert geared.delay_ticks == 0 and geared.boom_mass == 0.0
    for effect, names in ablation.EFFECTS.items():
        off, on = ablation.hardware(f"lab - {effect}"), ablation.hardware(f"ideal + {effect}")
        for name in names:
            assert getattr(off, name) == getattr(IDEAL, name), (effect, name)
            assert getattr(on, name) == getattr(LAB, name), (effect, name)
        assert off != LAB and on != IDEAL, effect  # every variant changes something


def test_a_tiny_ablation_pairs_every_variant_with_lab(tmp_path, capsys):
    out = tmp_path / "ablation.json"
    report = ablation.main(
        ["--starts", "2", "--duration", "0.6", "--workers", "1", "--variants", "lab",
         "lab - gear compliance", "--json", str(out)]
    )  # fmt: skip
    lab, rigid = report["variants"]["lab"], report["variants"]["lab - gear compliance"]
    assert lab["starts"] == rigid["starts"] == 2
    assert "saturation_minus_base" in rigid and "saturation_minus_base" not in lab
    assert len(report["records"]) == 4 and out.exists()
    assert "lab - gear compliance" in capsys.readouterr().out


def test_gains_out_of_the_box_are_refused():
    with pytest.raises(SystemExit):
        ablation.main(["--gains", "1", "2", "3", "4", "5", "6"])
