"""Two independent computations of the paper's grid supervisor: hybridsim
and a SciPy solve_ivp implementation written from the equations
(python/benchmarks/scipy_parking.py) give the same switches."""

import importlib.util
import json
import pathlib

import pytest

import hybridsim

pytest.importorskip("scipy")

BENCH = pathlib.Path(__file__).resolve().parents[1] / "benchmarks" / "scipy_parking.py"


def load_replica():
    spec = importlib.util.spec_from_file_location("scipy_parking", BENCH)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


@pytest.mark.parametrize("x0", [[-1.0, 2.0, 1.0], [1.5, -0.7, -2.0], [0.2, 1.9, 2.8]])
def test_scipy_and_hybridsim_switch_at_the_same_times_to_the_same_candidates(x0):
    replica = load_replica()
    doc = json.loads(replica.SCENARIO.read_text())
    doc["x0"] = x0
    sup = replica.Supervisor(doc)
    switches, y_end, _ = sup.simulate("DOP853", rtol=1e-10, atol=1e-12)
    r = hybridsim.run(doc)
    ours = [(e["t"], tuple(e["to"]["sigma"])) for e in r.events if e["kind"] in ("initial", "switch")]
    assert len(switches) == len(ours) >= 2, (switches, ours)
    for (ta, sa), (tb, sb) in zip(switches, ours):
        assert sa == sb, (switches, ours)
        assert abs(ta - tb) < 1e-7, (ta, tb)
    # The plant ends at the same point.
    assert max(abs(a - b) for a, b in zip(y_end[:3], r.y[-1, :3])) < 1e-7
