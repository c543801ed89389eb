"""Number and path spelling (dexmanip.formatting): one spelling of inf, zero and missing values everywhere."""

from __future__ import annotations

import json
import math

import numpy as np

from dexmanip.formatting import csv_number, fmt_value, json_matrix, json_number, json_vector, shown_path


def test_fmt_value():
    assert fmt_value(None) == ""
    assert fmt_value(math.inf) == "inf" and fmt_value(-math.inf) == "-inf"
    assert fmt_value(0.0) == "0" and fmt_value(-0.0) == "0"
    assert fmt_value(2.0080093658915346e-4) == "2.0080e-04"
    assert fmt_value(np.float64(1234.5), ".1f") == "1234.5"


def test_json_values_survive_json():
    assert json_number(None) is None
    assert json_number(math.inf) == "inf" and json_number(-math.inf) == "-inf"
    x = json_number(np.float64(0.1))
    assert type(x) is float and x == 0.1
    v = json_vector(np.array([[1, 2], [3, 4]]))
    assert v == [1.0, 2.0, 3.0, 4.0] and all(type(e) is float for e in v)
    assert json_vector(None) is None
    m = json_matrix(np.eye(2, dtype=np.float32))
    assert m == [[1.0, 0.0], [0.0, 1.0]]
    assert json.loads(json.dumps({"v": v, "m": m, "x": json_number(math.inf)})) == {"v": v, "m": m, "x": "inf"}


def test_csv_number_round_trips_exactly(rng):
    for x in rng.normal(size=50) * 10.0 ** rng.integers(-12, 12, 50):
        assert float(csv_number(x)) == x
    assert csv_number(None) == "" and csv_number(math.nan) == ""
    assert csv_number(math.inf) == "inf" and csv_number(-math.inf) == "-inf"


def test_shown_path_resolves_dot_dot_and_is_relative_to_the_working_folder(tmp_path, monkeypatch):
    (tmp_path / "models" / "hands").mkdir(parents=True)
    (tmp_path / "models" / "grasps").mkdir()
    hand = tmp_path / "models" / "hands" / "h.xml"
    hand.write_text("<mujoco/>")
    given = str(tmp_path / "models" / "grasps" / ".." / "hands" / "h.xml")
    monkeypatch.chdir(tmp_path)
    assert shown_path(given) == "models/hands/h.xml"
    monkeypatch.chdir(tmp_path / "models" / "grasps")  # outside the working folder: the absolute real path
    assert shown_path(given) == str(hand.resolve())
    # through a symlink the physical parent counts, as when the file is opened
    (tmp_path / "elsewhere" / "grasps").mkdir(parents=True)
    (tmp_path / "elsewhere" / "hands").mkdir()
    (tmp_path / "elsewhere" / "hands" / "h.xml").write_text("<mujoco/>")
    (tmp_path / "link").symlink_to(tmp_path / "elsewhere" / "grasps")
    monkeypatch.chdir(tmp_path)
    assert shown_path(str(tmp_path / "link" / ".." / "hands" / "h.xml")) == "elsewhere/hands/h.xml"
    assert shown_path("three_finger") == "three_finger"  # a built-in hand's name stays as it is
