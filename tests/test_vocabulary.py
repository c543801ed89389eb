"""The vocabulary (dexmanip.vocabulary): str enums, their parsing and their words."""

from __future__ import annotations

import json

import numpy as np
import pytest

from dexmanip import ConfigurationError, GraspedObject, UnknownChoice
from dexmanip.vocabulary import ContactModel, Coupling, Metric, OutputFormat, Shape, Status


def test_members_are_their_spellings():
    assert Metric("velocity") is Metric.VELOCITY
    assert Metric.FORCE == "force" and str(Metric.FORCE) == "force" and f"{Metric.ANGULAR}" == "angular"
    assert json.dumps({"m": Metric.VELOCITY}) == '{"m": "velocity"}'
    assert {Status.OK: 1}["ok"] == 1  # hash and equality of the string
    assert ContactModel.choices() == ["paper", "hard_finger", "soft_finger", "complete"]
    assert Coupling.choices() == ["pure", "free"]
    assert Status.choices() == ["ok", "singular", "colliding", "unreachable", "invalid", "failed", "lost"]
    assert Shape.choices() == ["sphere", "box", "cylinder"]
    assert OutputFormat.choices() == ["table", "markdown", "csv", "json"]


def test_parse_accepts_members_and_spellings_and_names_the_choices():
    assert Coupling.parse("free") is Coupling.FREE
    assert Coupling.parse(Coupling.PURE) is Coupling.PURE
    with pytest.raises(ConfigurationError, match=r"^metric 'speed' unknown; expected one of velocity, angular, force$"):
        Metric.parse("speed", "metric")
    with pytest.raises(ConfigurationError, match=r"^Shape 'cone' unknown; expected one of sphere, box, cylinder$"):
        Shape.parse("cone")
    with pytest.raises(ConfigurationError):
        Metric.parse(None, "metric")


def test_an_unknown_word_carries_the_option_the_value_and_the_choices():
    with pytest.raises(UnknownChoice) as info:
        ContactModel.parse("soft", "--contact-model")
    err = info.value
    assert isinstance(err, ConfigurationError)
    assert (err.what, err.value, err.choices) == ("--contact-model", "soft", tuple(ContactModel.choices()))
    with pytest.raises(UnknownChoice) as info:
        GraspedObject("cone", np.zeros(3))  # the object's shape goes through the same error
    assert (info.value.what, info.value.value, info.value.choices) == ("object shape", "cone", tuple(Shape.choices()))


def test_metric_words_and_units():
    table = {
        Metric.VELOCITY: ("M_v", "p", "m^2", "m", "J_Cv", "m^-2", "M_v(p) [m^2]"),
        Metric.ANGULAR: ("M_w", "k", "1", "1", "J_Cw", "1", "M_w(k) [dimensionless]"),
        Metric.FORCE: ("M_f", "p", "m^-2", "m^-1", "J_Cf", "m^2", "M_f(p) [m^-2]"),
    }
    for m, (sym, arg, units, semi, mat, mat_units, label) in table.items():
        assert (m.symbol, m.argument, m.units, m.semi_axis_units) == (sym, arg, units, semi)
        assert (m.matrix_name, m.matrix_units, m.label) == (mat, mat_units, label)
        assert m.description.startswith(f"{sym}({arg}):") and m.units_text in m.description
    assert Metric.ANGULAR.units_text == "dimensionless" and Metric.VELOCITY.units_text == "m^2"


def test_every_word_has_a_description():
    for enum in (ContactModel, Coupling, Status, Shape):
        texts = [m.description for m in enum]
        assert all(isinstance(t, str) and len(t) > 10 for t in texts)
        assert len(set(texts)) == len(texts)
