"""Sweep files (dexmanip.io.sweeps): fields, overrides, budgets from the caller, errors naming the field."""

from __future__ import annotations

import time

import numpy as np
import pytest
import yaml
from conftest import S1_FILE, small_sweep

from dexmanip import GraspSpecError, load_grasp
from dexmanip.io.sweeps import MAX_CANDIDATES, MAX_IK_RESTARTS, directions_array, load_sweep
from dexmanip.vocabulary import Coupling, Metric


def test_fields_of_a_sweep_file(tmp_path):
    p = load_sweep(small_sweep(tmp_path, ik_restarts=2, penetration_tolerance=1e-3, metric="force"))
    assert p.name == "small" and p.metric is Metric.FORCE and p.coupling is Coupling.PURE
    assert (p.seed, p.top_k, p.ik_restarts, p.penetration_tolerance) == (11, 3, 2, 1e-3)
    np.testing.assert_array_equal(p.task_directions, [[0.0, 0.0, 1.0], [1.0, 0.0, 0.0]])
    assert p.source == str(tmp_path / "small.yaml")
    base = load_grasp(S1_FILE)
    assert [c.name for c in p.contacts] == ["c1", "c2", "c3"]
    np.testing.assert_array_equal(p.base.q, base.q)
    np.testing.assert_array_equal(p.q_start, base.q)


def test_overrides_replace_the_files_fields(tmp_path):
    path = small_sweep(tmp_path)
    p = load_sweep(path, seed=3, top_k=1, metric="angular", task_direction=[0, 3, 4], coupling="free")
    assert (p.seed, p.top_k, p.metric, p.coupling) == (3, 1, "angular", "free")
    np.testing.assert_allclose(p.task_directions, [[0.0, 0.6, 0.8]], atol=1e-15)
    same = load_sweep(path, seed=None)  # None leaves a field as the file has it
    assert same.seed == 11
    assert not np.array_equal(p.candidates[0], same.candidates[0])  # the seed drives the samples


def test_relative_and_inline_bases(tmp_path):
    sub = tmp_path / "g"
    sub.mkdir()
    (sub / "s1.yaml").write_text(S1_FILE.read_text())
    assert load_sweep(small_sweep(tmp_path, base="g/s1.yaml")).base.name == "paper_s1"
    inline = yaml.safe_load(S1_FILE.read_text())
    inline["object"]["radius"] = -0.02
    with pytest.raises(GraspSpecError) as info:
        load_sweep(small_sweep(tmp_path, base=inline))
    assert info.value.field == "base.object.radius" and info.value.path == str(tmp_path / "small.yaml")
    bad = yaml.safe_load(S1_FILE.read_text())
    bad["object"]["radius"] = -0.02
    (sub / "bad.yaml").write_text(yaml.safe_dump(bad))
    with pytest.raises(GraspSpecError) as info:  # an error inside a base file names that file
        load_sweep(small_sweep(tmp_path, base="g/bad.yaml"))
    assert info.value.field == "object.radius" and info.value.path == str(sub / "bad.yaml")


def test_budgets_come_from_the_caller(tmp_path):
    path = small_sweep(tmp_path, ik_restarts=5)
    assert MAX_CANDIDATES == 2_000_000 and MAX_IK_RESTARTS == 64
    with pytest.raises(GraspSpecError) as info:
        load_sweep(path, max_candidates=63)
    assert info.value.field == "regions" and "64 candidates exceed the budget of 63" in str(info.value)
    assert "--max-candidates" in str(info.value)
    assert load_sweep(path, max_candidates=64).n_candidates == 64
    with pytest.raises(GraspSpecError) as info:
        load_sweep(path, max_ik_restarts=4)
    assert info.value.field == "ik_restarts" and "5 exceeds the budget of 4; raise --max-ik-restarts" in str(info.value)


def test_huge_sweeps_are_refused_before_sampling(tmp_path):
    big = {"azimuth_deg": [0.0, 10.0], "elevation_deg": [0.0, 10.0], "samples": 2**21}
    path = small_sweep(tmp_path, regions={"c1": big, "c2": big, "c3": big})
    t0 = time.perf_counter()
    with pytest.raises(GraspSpecError, match=r"field 'regions': 9223372036854775808 candidates exceed the budget"):
        load_sweep(path)
    assert time.perf_counter() - t0 < 5.0  # nothing was sampled (2**21 points per region would take longer)


@pytest.mark.parametrize(
    ("change", "field", "words"),
    [
        ({"regions": {"c9": {"azimuth_deg": [0, 1], "elevation_deg": [0, 1], "samples": 2}}}, "regions", "c1"),
        (
            {"regions": {"c1": {"azimuth_deg": [0, 1], "elevation_deg": [0, 1], "samples": 2, "grid": [1, 1]}}},
            "regions.c1",
            "exactly one of grid",
        ),
        ({"regions": {"c1": {"azimuth_deg": [0, 1], "elevation_deg": [0, 95], "samples": 2}}}, "regions.c1", "-90"),
        (
            {"regions": {"c1": {"azimuth_deg": [10, 1], "elevation_deg": [0, 5], "samples": 2}}},
            "regions.c1",
            "low <= high",
        ),
        ({"regions": {"c1": {"azimuth_deg": [0, 1], "elevation_deg": [0, 5], "grid": [0, 2]}}}, "regions.c1", ">= 1"),
        ({"regions": {}}, "regions", "at least 1"),
        ({"metrc": "force"}, "metrc", "unknown key"),
        ({"task_direction": [0, 0, 0]}, "task_direction", "zero length"),
        ({"task_direction": [[0, 0, 1], [0, 0, 0]]}, "task_direction", "zero length"),
        ({"base": "nope.yaml"}, "base", "not found"),
        ({"top_k": -1}, "top_k", "greater than or equal to 0"),
        ({"seed": 1.5}, "seed", "expected an integer"),
        ({"max_candidates": 10}, "max_candidates", "unknown key"),
    ],
)
def test_sweep_file_errors_name_the_field(tmp_path, change, field, words):
    path = small_sweep(tmp_path, **change)
    with pytest.raises(GraspSpecError) as info:
        load_sweep(path)
    assert info.value.field == field and info.value.path == str(path)
    assert words in str(info.value)


def test_directions_array():
    np.testing.assert_allclose(directions_array([0, 0, 2]), [[0.0, 0.0, 1.0]])
    np.testing.assert_allclose(directions_array([[1, 0, 0], [0, 2, 0]]), np.eye(3)[:2])


def test_a_bad_region_is_one_plain_sentence(tmp_path):
    from conftest import S1_FILE

    from dexmanip.errors import GraspSpecError

    file = tmp_path / "bad.yaml"
    file.write_text(
        f"name: bad\nbase: {S1_FILE}\nregions:\n"
        "  c2: {azimuth_deg: [280.0, 320.0], elevation_deg: [-30.0, 130.0], grid: [2, 2]}\n"
    )
    with pytest.raises(GraspSpecError) as info:
        load_sweep(file)
    assert str(info.value).endswith(
        "field 'regions.c2': elevation_deg must be [low, high] within [-90, 90], got [-30.0, 130.0]"
    )
