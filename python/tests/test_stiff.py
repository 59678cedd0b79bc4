"""The stiff methods from Python: chosen with solver__method, counted in
stats, and a shipped stiff model checked against its closed form (the ball
on a stiff floor lands first at sqrt(2 h0 / g), kicked again half a second
later). Expected values are closed forms, never an earlier run."""

import math
import pathlib

import pytest

import hybridsim

ROOT = pathlib.Path(__file__).resolve().parents[2]
BALL = ROOT / "models" / "stiff-ball-floor.json"


@pytest.mark.parametrize("method", ["radau5", "rodas5p", "auto"])
def test_a_stiff_method_is_chosen_by_name_and_counted(method):
    r = hybridsim.run(BALL, solver__method=method)
    assert r.outcome["status"] == "completed"
    assert r.stats["method"] == method
    assert r.stats["jac_evals"] > 0
    assert r.stats["lu_decompositions"] > 0
    # A JSON automaton's Jacobian is symbolic: no difference quotients.
    assert r.stats["jac_rhs_evals"] == 0
    first = r.events[0]["t"]
    assert abs(first - math.sqrt(2 * 1.0 / 9.81)) < 1e-6
    assert abs(r.events[1]["t"] - (first + 0.5)) < 1e-12


def test_a_misspelt_method_is_an_error_naming_the_field():
    with pytest.raises(hybridsim.ScenarioError, match="method"):
        hybridsim.run(BALL, solver__method="radau")
