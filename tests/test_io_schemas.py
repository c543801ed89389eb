"""File schemas (dexmanip.io.schemas): strict keys and numbers, one-line errors naming the field."""

from __future__ import annotations

import pytest
import yaml
from conftest import S1_FILE

from dexmanip import GraspSpecError
from dexmanip.io.schemas import ComparisonSpec, GraspSpec, RegionSpec, SweepSpec, validate

BASE = yaml.safe_load(S1_FILE.read_text())


def grasp_data(**changes):
    data = yaml.safe_load(yaml.safe_dump(BASE))
    data.update(changes)
    return data


def test_a_valid_grasp_and_its_defaults():
    spec = validate(GraspSpec, BASE, "s1.yaml")
    assert spec.name == "paper_s1" and spec.model == "paper" and spec.reference_point == "com"
    assert spec.surface_tolerance == 1e-4 and spec.ik_tolerance == 1e-6
    assert spec.contacts[1].point == pytest.approx([0.010, -0.017320508075688773, 0.0])


@pytest.mark.parametrize(
    ("field", "value"),
    [("surface_tolerance", True), ("ik_tolerance", False)],
)
def test_number_fields_refuse_booleans(field, value):
    with pytest.raises(GraspSpecError) as info:
        validate(GraspSpec, grasp_data(**{field: value}), "g.yaml")
    assert info.value.field == field and "expected a number, got a boolean" in str(info.value)


def test_nested_number_fields_refuse_booleans():
    data = grasp_data()
    data["object"]["radius"] = True
    with pytest.raises(GraspSpecError, match=r"g\.yaml: field 'object\.radius': expected a number, got a boolean"):
        validate(GraspSpec, data, "g.yaml")
    data = grasp_data()
    data["contacts"][2]["point"] = [0.0, True, 0.0]
    with pytest.raises(GraspSpecError) as info:
        validate(GraspSpec, data, "g.yaml")
    assert info.value.field == "contacts[2].point[1]"


def test_integer_fields_refuse_booleans_and_fractions():
    region = {"azimuth_deg": [0, 10], "elevation_deg": [0, 10]}
    with pytest.raises(GraspSpecError, match="expected an integer, got a boolean"):
        validate(RegionSpec, {**region, "samples": True}, "s.yaml")
    with pytest.raises(GraspSpecError, match=r"expected an integer, got 2\.5"):
        validate(RegionSpec, {**region, "samples": 2.5}, "s.yaml")
    assert validate(RegionSpec, {**region, "samples": 2.0}, "s.yaml").samples == 2
    with pytest.raises(GraspSpecError, match="exactly one of grid"):
        validate(RegionSpec, region, "s.yaml")


def test_unknown_keys_list_the_schema_they_belong_to():
    data = grasp_data()
    data["object"]["colour"] = "red"
    with pytest.raises(GraspSpecError) as info:
        validate(GraspSpec, data, "g.yaml")
    assert info.value.field == "object.colour"
    assert "unknown key; expected one of: shape, position, orientation_rpy, radius, size, length" in str(info.value)


def test_not_a_mapping_and_a_prefix():
    with pytest.raises(GraspSpecError, match=r"x\.yaml: field '\(top level\)': expected a mapping of fields, got list"):
        validate(GraspSpec, [1, 2], "x.yaml")
    with pytest.raises(GraspSpecError) as info:
        validate(ComparisonSpec, {"sets": ["a.yaml"], "penetration_tolerance": -1.0}, "c.yaml", prefix="outer")
    assert info.value.field == "outer.penetration_tolerance" and ">= 0" in info.value.reason


def test_nan_and_inf_are_refused():
    for bad in (float("nan"), float("inf")):
        with pytest.raises(GraspSpecError, match="finite"):
            validate(GraspSpec, grasp_data(surface_tolerance=bad), "g.yaml")


def test_sweep_files_have_no_budget_key():
    base = {"base": "s1.yaml", "regions": {"c1": {"azimuth_deg": [0, 1], "elevation_deg": [0, 1], "samples": 2}}}
    assert validate(SweepSpec, base, "s.yaml").top_k == 5
    with pytest.raises(GraspSpecError) as info:
        validate(SweepSpec, {**base, "max_candidates": 10}, "s.yaml")
    assert info.value.field == "max_candidates" and "unknown key" in str(info.value)
