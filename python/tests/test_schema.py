"""The scenario schema (``hybridsim.scenario_schema()``, ``hybridsim
schema``) against the loader: two independent judges of a scenario file —
a JSON Schema validator and hybridsim's own parser — must agree on every
shipped scenario and on each structural mistake made in it."""

import copy
import json
import pathlib

import jsonschema
import pytest

import hybridsim

ROOT = pathlib.Path(__file__).resolve().parents[2]
SCENARIOS = sorted(p for p in (ROOT / "models").glob("*.json") if "model" in json.loads(p.read_text()))
COMMON = {"model", "description", "t0", "t_end", "solver", "events", "output"}


@pytest.fixture(scope="module")
def validator():
    schema = hybridsim.scenario_schema()
    jsonschema.Draft202012Validator.check_schema(schema)
    return jsonschema.Draft202012Validator(schema)


def loader_accepts(doc):
    """The loader's verdict, on a short run (a valid file then runs for a
    hundredth of a time unit; every mistake below is found before it)."""
    doc = copy.deepcopy(doc)
    if isinstance(doc.get("t_end"), (int, float)):
        doc["t_end"] = doc.get("t0", 0.0) + 0.01
    try:
        hybridsim.run(doc)
        return True
    except hybridsim.ScenarioError:
        return False


def mistakes(doc):
    """Structural mistakes a schema can see, each as (what, document)."""
    out = []
    bad = copy.deepcopy(doc)
    bad["t_ned"] = 1.0
    out.append(("a misspelt top-level field", bad))
    bad = copy.deepcopy(doc)
    bad.setdefault("solver", {})["rtoll"] = 1e-6
    out.append(("a misspelt solver option", bad))
    bad = copy.deepcopy(doc)
    bad.setdefault("solver", {})["method"] = "dopri6"
    out.append(("an unknown method", bad))
    bad = copy.deepcopy(doc)
    bad.setdefault("events", {})["max_jumps_per_instant"] = "many"
    out.append(("an event option of the wrong type", bad))
    bad = copy.deepcopy(doc)
    bad["t_end"] = "ten"
    out.append(("t_end not a number", bad))
    bad = copy.deepcopy(doc)
    del bad["model"]
    out.append(("no model", bad))
    own = [k for k in doc if k not in COMMON]
    if own:
        bad = copy.deepcopy(doc)
        bad[own[0] + "x"] = bad.pop(own[0])
        out.append((f"the model's field {own[0]!r} misspelt", bad))
    return out


def test_the_schema_is_a_valid_draft_2020_12_schema_naming_every_model(validator):
    names = validator.schema["properties"]["model"]["enum"]
    for p in SCENARIOS:
        assert json.loads(p.read_text())["model"] in names


@pytest.mark.parametrize("path", SCENARIOS, ids=lambda p: p.name)
def test_every_shipped_scenario_is_valid_for_both(validator, path):
    doc = json.loads(path.read_text())
    errors = [e.message for e in validator.iter_errors(doc)]
    assert errors == [], errors
    assert loader_accepts(doc)


@pytest.mark.parametrize("path", SCENARIOS, ids=lambda p: p.name)
def test_both_reject_each_structural_mistake(validator, path):
    doc = json.loads(path.read_text())
    for what, bad in mistakes(doc):
        schema_ok = validator.is_valid(bad)
        assert not schema_ok, f"{path.name}: the schema accepts {what}"
        assert not loader_accepts(bad), f"{path.name}: the loader accepts {what}"


def test_a_field_of_another_model_is_rejected_by_both(validator):
    ball = json.loads((ROOT / "models" / "bouncing-ball.json").read_text())
    thermostat = json.loads((ROOT / "models" / "thermostat.json").read_text())
    foreign = next(k for k in thermostat if k not in COMMON and k not in ball)
    ball[foreign] = thermostat[foreign]
    assert not validator.is_valid(ball)
    assert not loader_accepts(ball)
