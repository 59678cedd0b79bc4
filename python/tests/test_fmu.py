"""FMUs from Python (``hybridsim.run`` with ``"model": "fmu"``), against
FMPy (an independent importer, with SUNDIALS CVode) on the same test FMUs
(tests/fmu, built by scripts/build_test_fmus.py), in FMI 2.0 and 3.0."""

import math
import pathlib
import subprocess
import sys

import numpy as np
import pytest

import hybridsim

fmpy = pytest.importorskip("fmpy")

ROOT = pathlib.Path(__file__).resolve().parents[2]
G = 9.81
# CVode at relative tolerance 1e-8 locates the roots of its own solution:
# an impact time is off by about (error in h) / |v| ~ 1e-8 · 1 m / 4 m/s;
# 1e-6 leaves a factor of 100 for the accumulation over the bounces.
EVENT_TOL = 1e-6


@pytest.fixture(scope="module")
def fmus(tmp_path_factory):
    out = tmp_path_factory.mktemp("fmus")
    subprocess.run([sys.executable, str(ROOT / "scripts" / "build_test_fmus.py"), str(out)], check=True)
    return out


def ours(path, t_end, **fields):
    doc = {"model": "fmu", "fmu": str(path), "t_end": t_end, "solver": {"rtol": 1e-10, "atol": 1e-12}}
    doc.update(fields)
    return hybridsim.run(doc)


def theirs(path, t_end, grid=None, **kw):
    return fmpy.simulate_fmu(
        str(path),
        fmi_type="ModelExchange",
        stop_time=t_end,
        relative_tolerance=1e-8,
        output_interval=grid or t_end / 200,
        **kw,
    )


def fmpy_event_times(result, name):
    """The instants at which FMPy's result has two rows (before and after
    an event) with different values of `name`."""
    t, x = result["time"], result[name]
    return [t[k] for k in range(1, len(t)) if t[k] == t[k - 1] and x[k] != x[k - 1]]


@pytest.mark.parametrize("version", [2, 3])
def test_ball_impacts_agree_with_fmpy_and_the_closed_form(fmus, version):
    path = fmus / f"ball-fmi{version}.fmu"
    r = ours(path, 2.0)
    mine = [e["t"] for e in r.events]
    other = fmpy_event_times(theirs(path, 2.0), "v")
    assert len(mine) == len(other) == 4
    t1 = math.sqrt(2 / G)
    assert abs(mine[0] - t1) < 1e-9
    for a, b in zip(mine, other):
        assert abs(a - b) < EVENT_TOL, (a, b)


@pytest.mark.parametrize("version", [2, 3])
def test_parameters_by_keyword_reach_the_fmu(fmus, version):
    path = fmus / f"ball-fmi{version}.fmu"
    r = hybridsim.run({"model": "fmu", "fmu": str(path), "t_end": 1.2}, parameters__e=0.5)
    other = fmpy_event_times(theirs(path, 1.2, start_values={"e": 0.5}), "v")
    assert [round(e["t"], 5) for e in r.events] == [round(t, 5) for t in other]
    with pytest.raises(hybridsim.ScenarioError, match="did you mean"):
        hybridsim.run({"model": "fmu", "fmu": str(path), "t_end": 1.0}, parameters__ee=0.5)


@pytest.mark.parametrize("version", [2, 3])
def test_van_der_pol_agrees_with_fmpy_on_its_output_grid(fmus, version):
    path = fmus / f"vanderpol-fmi{version}.fmu"
    other = theirs(path, 10.0, grid=0.5)
    grid = sorted(set(float(t) for t in other["time"]))
    r = ours(path, 10.0, output={"t_eval": grid, "steps": False})
    x = r.y[:, r.state_names.index("x")]
    theirs_x = np.interp(r.t, other["time"], other["x"])
    # CVode at rtol 1e-8 against DP5 at 1e-10: the reference's own error.
    assert np.max(np.abs(x - theirs_x)) < 1e-5


@pytest.mark.parametrize("version", [2, 3])
def test_stair_time_events_agree_with_fmpy(fmus, version):
    path = fmus / f"stair-fmi{version}.fmu"
    r = ours(path, 5.5)
    assert [e["t"] for e in r.events] == [1.0, 2.0, 3.0, 4.0, 5.0]
    assert fmpy_event_times(theirs(path, 5.5, grid=0.25), "counter") == [1.0, 2.0, 3.0, 4.0, 5.0]


@pytest.mark.parametrize("version", [2, 3])
def test_event_iteration_and_terminate_agree_with_fmpy(fmus, version):
    it = fmus / f"iteration-fmi{version}.fmu"
    r = ours(it, 2.0)
    assert len(r.events) == 1 and r.events[0]["to"]["d"] == 2.0
    other = theirs(it, 2.0)
    assert other["d"][-1] == 2.0
    assert abs(r.events[0]["t"] - fmpy_event_times(other, "d")[0]) < EVENT_TOL
    stop = fmus / f"terminate-fmi{version}.fmu"
    r = ours(stop, 2.0)
    assert r.outcome["status"] == "stopped"
    assert abs(r.outcome["t"] - theirs(stop, 2.0)["time"][-1]) < EVENT_TOL
