"""The Python API: every call, its arrays, its errors, the GIL, and one of
the paper's claims. Expected values come from closed forms or from a second
computation, never from an earlier run."""

import json
import math
import pathlib
import threading
import time

import numpy as np
import pytest

import hybridsim

ROOT = pathlib.Path(__file__).resolve().parents[2]
MODELS = ROOT / "models"
G = 9.81


def ball(**fields):
    doc = json.loads((MODELS / "bouncing-ball.json").read_text())
    doc.update(fields)
    return doc


def test_run_accepts_a_path_a_pathlike_a_json_string_and_a_dict_alike():
    path = MODELS / "thermostat.json"
    results = [
        hybridsim.run(str(path)),
        hybridsim.run(path),
        hybridsim.run(path.read_text()),
        hybridsim.run(json.loads(path.read_text())),
    ]
    first = results[0]
    for r in results[1:]:
        np.testing.assert_array_equal(r.t, first.t)
        np.testing.assert_array_equal(r.y, first.y)
        assert [e["t"] for e in r.events] == [e["t"] for e in first.events]


def test_arrays_have_numpy_dtypes_and_shapes_and_end_at_the_final_point():
    r = hybridsim.run(MODELS / "parking-exact.json")
    n = len(r.t)
    assert r.t.dtype == np.float64 and r.t.shape == (n,)
    assert r.j.dtype == np.int64 and r.j.shape == (n,)
    assert r.y.dtype == np.float64 and r.y.shape == (n, len(r.state_names))
    assert r.y.flags.c_contiguous
    assert r.mode.shape == (n,) and r.kind.shape == (n,)
    assert np.all(np.diff(r.t) >= 0)
    assert np.all(np.diff(r.j) >= 0)
    assert r.t[-1] == r.final["t"] and r.j[-1] == r.final["j"]
    np.testing.assert_array_equal(r.y[-1], r.final["x"])
    assert r.state_names[:3] == ["x1", "x2", "theta"]
    assert r.kind[0] == "start"


def test_every_jump_has_both_limits_as_samples_in_its_old_and_new_mode():
    r = hybridsim.run(MODELS / "thermostat.json")
    jumps = [e for e in r.events if e["cause"] != "initial"]
    assert len(jumps) >= 5
    for e in jumps:
        pre = np.flatnonzero((r.t == e["t"]) & (r.j == e["j"]) & (r.kind == "pre_jump"))
        post = np.flatnonzero((r.t == e["t"]) & (r.j == e["j"] + 1) & (r.kind == "post_jump"))
        assert len(pre) == 1 and len(post) == 1, e
        np.testing.assert_array_equal(r.y[pre[0]], e["y_minus"])
        np.testing.assert_array_equal(r.y[post[0]], e["y_plus"])
        label = lambda m: m if isinstance(m, str) else json.dumps(m, separators=(",", ":"))
        assert r.mode[pre[0]] == label(e["from"])
        assert r.mode[post[0]] == label(e["to"]) != label(e["from"])


def test_overrides_as_keywords_dotted_paths_and_a_set_dict():
    base = hybridsim.run(MODELS / "bouncing-ball.json")
    r = hybridsim.run(MODELS / "bouncing-ball.json", t_end=1.0, solver__rtol=1e-8, set={"x0[0]": 5.0})
    assert r.t[-1] == 1.0
    assert r.y[0, 0] == 5.0
    assert r.report["scenario"].endswith("bouncing-ball.json")
    # Free fall from 5 m: h(1) = 5 − g/2 before the first impact (t = 1.0096).
    assert abs(r.y[-1, 0] - (5.0 - G / 2)) < 1e-6
    assert len(base.t) != len(r.t)
    # A trailing underscore names a field that is a Python keyword.
    lam = hybridsim.run(MODELS / "parking-exact.json", lambda_=0.5, t_end=2.0)
    assert lam.report["outcome"]["status"] == "completed"
    # NumPy values are taken as the numbers they hold.
    numpy_values = hybridsim.run(MODELS / "bouncing-ball.json", t_end=np.float64(1.0), x0=np.array([5.0, 0.0]))
    plain = hybridsim.run(MODELS / "bouncing-ball.json", t_end=1.0, x0=[5.0, 0.0])
    np.testing.assert_array_equal(numpy_values.y, plain.y)


def test_bouncing_ball_impacts_match_the_closed_form_and_the_run_ends_zeno_without_raising():
    r = hybridsim.run(MODELS / "bouncing-ball.json")
    t1 = math.sqrt(2 * 10.0 / G)
    e = 0.8
    impacts = [ev["t"] for ev in r.events]
    expected = [t1]
    for k in range(1, 10):
        expected.append(expected[-1] + 2 * t1 * e**k)
    np.testing.assert_allclose(impacts[:10], expected, rtol=0, atol=1e-8)
    assert r.outcome["status"] == "zeno"
    assert abs(r.outcome["t_accumulation"] - t1 * (1 + e) / (1 - e)) < 1e-3


def test_dense_output_answers_y_at_any_t_and_both_limits_at_a_jump():
    r = hybridsim.run(MODELS / "bouncing-ball.json", output={"dense": True}, t_end=3.0)
    t1 = math.sqrt(2 * 10.0 / G)
    for t in [0.1, 0.77, 1.234]:
        np.testing.assert_allclose(r.at(t), [10.0 - G * t * t / 2, -G * t], rtol=0, atol=1e-9)
    # At the first impact (located within 1e-9 of the closed form): falling
    # before, rising with the restitution after.
    impact = r.events[0]["t"]
    assert abs(impact - t1) < 1e-9
    v1 = -G * t1
    np.testing.assert_allclose(r.at_left(impact), [0.0, v1], rtol=0, atol=1e-8)
    np.testing.assert_allclose(r.at(impact), [0.0, -0.8 * v1], rtol=0, atol=1e-8)
    with pytest.raises(ValueError, match="outside"):
        r.at(5.0)
    plain = hybridsim.run(MODELS / "bouncing-ball.json", t_end=3.0)
    with pytest.raises(ValueError, match="output.dense"):
        plain.at(1.0)


def test_components_select_columns_and_their_names():
    r = hybridsim.run(MODELS / "parking-exact.json", output={"components": ["theta", "x1"]}, t_end=3.0)
    full = hybridsim.run(MODELS / "parking-exact.json", t_end=3.0)
    assert r.state_names == ["theta", "x1"]
    np.testing.assert_array_equal(r.y, full.y[:, [2, 0]])


@pytest.mark.parametrize(
    "call, field",
    [
        (lambda: hybridsim.run(MODELS / "bouncing-ball.json", t_end=-1.0), "t_end"),
        (lambda: hybridsim.run(MODELS / "bouncing-ball.json", restitution="high"), "restitution"),
        (lambda: hybridsim.run(MODELS / "bouncing-ball.json", gravty=9.81), "gravty"),
        (lambda: hybridsim.run(MODELS / "bouncing-ball.json", set={"x0[7]": 1.0}), "x0"),
        (lambda: hybridsim.run(MODELS / "no-such-file.json"), "no-such-file.json"),
        (lambda: hybridsim.run({"model": "bouncing-bal"}), "model"),
        (lambda: hybridsim.run('{"model": "bouncing-ball",'), "<string>"),
        (lambda: hybridsim.run(MODELS / "bouncing-ball.json", x0=float("nan")), "x0"),
    ],
)
def test_bad_input_raises_scenario_error_naming_the_field(call, field):
    with pytest.raises(hybridsim.ScenarioError) as info:
        call()
    assert field in str(info.value), str(info.value)
    assert isinstance(info.value, ValueError)


def test_a_failed_run_returns_its_outcome():
    # A step limit of 10 steps: the run stops with an error outcome.
    r = hybridsim.run(MODELS / "parking-exact.json", solver__max_steps=10)
    assert r.outcome["status"] == "error"
    assert "step limit" in r.outcome["message"]
    assert len(r.t) > 0


def test_the_paper_exact_scenario_switches_five_times_and_sigma_ends_at_p_star():
    r = hybridsim.run(MODELS / "parking-exact.json")
    assert r.summary["switches"] == 5
    assert r.summary["sigma"] == r.summary["p_true"] == [1.0, 1.0]
    assert r.status == "completed"
    # |x_u| decreases over the run (Theorem 1: x_u → 0).
    x_u = np.linalg.norm(r.y[:, :3], axis=1)
    assert x_u[-1] < 0.05 * x_u[0]


def test_the_gil_is_released_while_a_run_goes_on():
    # A run in a second thread; this thread keeps running Python meanwhile.
    # With the GIL held for the run, this loop would stall for all of it;
    # released, it never waits longer than a GIL switch. (A behaviour, not a
    # speed: the earlier form of this test compared the wall time of two
    # threads against one and failed on a loaded 2-core machine.)
    scenario = MODELS / "parking-exact.json"
    fields = {"t_end": 1000.0, "solver": {"rtol": 1e-12, "atol": 1e-14}, "output": {"steps": False}}
    hybridsim.run(scenario, **fields)  # warm up
    th = threading.Thread(target=hybridsim.run, args=(scenario,), kwargs=fields)
    longest = 0.0
    start = last = time.perf_counter()
    th.start()
    while th.is_alive():
        now = time.perf_counter()
        longest = max(longest, now - last)
        last = now
    th.join()
    duration = last - start
    assert duration > 0.05, f"the run is too short to watch: {duration:.3f} s"
    assert longest < 0.5 * duration, f"this thread stalled {longest:.3f} s of a {duration:.3f} s run"


def test_sweep_returns_records_in_run_order_independent_of_jobs():
    vary = [{"path": "x0", "uniform": [[-2, -2, -3], [2, 2, 3]], "n": 12}]
    a = hybridsim.sweep(MODELS / "parking-exact.json", vary, jobs=1, seed=5)
    b = hybridsim.sweep(MODELS / "parking-exact.json", vary, jobs=2, seed=5)
    assert a == b
    assert [r["run"] for r in a] == list(range(12))
    assert all(r["status"] == "completed" for r in a)
    xs = [r["set"]["x0"] for r in a]
    assert all(-2 <= x[0] <= 2 and -3 <= x[2] <= 3 for x in xs)
    assert len({tuple(x) for x in xs}) == 12


def test_sweep_from_a_dict_with_values_and_zip():
    doc = json.loads((MODELS / "bouncing-ball.json").read_text())
    recs = hybridsim.sweep(
        doc,
        [{"path": "x0[0]", "values": [1.0, 4.0, 9.0]}, {"path": "t_end", "values": [0.2, 0.3, 0.4]}],
        combine="zip",
    )
    assert [r["set"] for r in recs] == [{"x0[0]": 1.0, "t_end": 0.2}, {"x0[0]": 4.0, "t_end": 0.3}, {"x0[0]": 9.0, "t_end": 0.4}]
    for r in recs:
        h0, t = r["set"]["x0[0]"], r["set"]["t_end"]
        if t < math.sqrt(2 * h0 / G):
            assert abs(r["final"]["x"][0] - (h0 - G * t * t / 2)) < 1e-8


def test_run_record_is_the_record_a_sweep_keeps():
    scenario = MODELS / "parking-exact.json"
    x0 = [0.3, -1.2, 2.0]
    rec = hybridsim.run_record(scenario, set={"x0": x0})
    swept = hybridsim.sweep(scenario, [{"path": "x0", "values": [x0]}])[0]
    assert rec == swept  # both are run 0 with the same `set`


@pytest.mark.parametrize(
    "vary, field",
    [
        ([{"path": "x0", "uniform": [[-1, -1, -1], [1, 1, 1]], "n": 0}], "n"),
        ([{"path": "solver.rtol", "linspace": [1e-8, 1e-6, 0]}], "linspace"),
        ([{"path": "no_such_field", "values": [1]}], "no_such_field"),
        ([{"values": [1]}], "path"),
    ],
)
def test_a_bad_sweep_raises_scenario_error_naming_the_field(vary, field):
    with pytest.raises(hybridsim.ScenarioError) as info:
        hybridsim.sweep(MODELS / "parking-exact.json", vary)
    assert field in str(info.value), str(info.value)


def test_to_pandas_when_pandas_is_installed():
    pd = pytest.importorskip("pandas")
    recs = hybridsim.sweep(MODELS / "bouncing-ball.json", [{"path": "x0[0]", "values": [1.0, 2.0]}])
    df = recs.to_pandas()
    assert isinstance(df, pd.DataFrame) and len(df) == 2
    assert list(df["set.x0[0]"]) == [1.0, 2.0]


def test_repr_html_and_plot():
    r = hybridsim.run(MODELS / "parking-exact.json")
    html = r._repr_html_()
    assert "completed" in html and "switches" in html and "<table>" in html
    assert "parking" in repr(r)
    plt = pytest.importorskip("matplotlib.pyplot")
    ax = r.plot(components=["x1", "x2", "theta"])
    assert len(ax.get_lines()) >= 3 + len(r.events)
    plt.close("all")


def test_a_run_that_keeps_no_samples_has_empty_arrays_of_the_right_width():
    r = hybridsim.run(MODELS / "thermostat.json", output__in_memory=False)
    full = hybridsim.run(MODELS / "thermostat.json")
    assert r.t.shape == (0,) and r.y.shape == (0, full.y.shape[1])
    assert [e["t"] for e in r.events] == [e["t"] for e in full.events]


TANK = MODELS / "automaton-sump-tank.json"


def test_a_misspelt_parameter_keyword_raises_naming_it():
    with pytest.raises(hybridsim.ScenarioError, match=r"parameters\.Qpp.*did you mean `Qp`"):
        hybridsim.run(TANK, parameters__Qpp=0.02)
    with pytest.raises(hybridsim.ScenarioError, match=r"Qpp"):
        hybridsim.sweep(TANK, [{"path": "parameters.Qpp", "values": [0.02, 0.04]}])
    # Spelt right, it is taken: the pump drains at (Qp - Qin)/A from h_high
    # to h_low after starting at t = 50.
    r = hybridsim.run(TANK, parameters__Qp=0.05)
    stop = next(e for e in r.report["edges"] if e["name"] == "stop")
    assert stop["first_t"] == pytest.approx(50 + 1.0 / 0.04, abs=1e-9)


def test_warnings_are_reported_and_strict_makes_them_errors():
    doc = json.loads(TANK.read_text())
    doc["parameters"]["spare"] = 1.0
    r = hybridsim.run(doc)
    assert any("parameters.spare" in w for w in r.report["warnings"])
    with pytest.raises(hybridsim.ScenarioError, match=r"parameters\.spare"):
        hybridsim.run(doc, strict=True)
