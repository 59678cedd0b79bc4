"""The shipped stiff models (models/stiff-*.json) in SciPy: the same
equations and the same events written with solve_ivp (a segment per mode,
terminal events, the jump applied between segments, time events as segment
ends), run with LSODA, BDF and Radau at the scenario's tolerances, against
hybridsim's methods on the same files (the engine's own time, stats.wall_s,
best of several runs, through the Python package if it is installed, else
`hybridsim run --json`).

    python python/benchmarks/scipy_stiff.py [path/to/hybridsim]

Prints one table per model: time, right-hand-side evaluations, Jacobians, LU
factorizations, events, and the largest event-time difference from
hybridsim's radau5 at rtol 1e-11 (the reference of tests/stiff_models.rs).
With target/stiff_cvode built (sh peers/cvode/build.sh, which needs Debian's
libsundials-dev), SUNDIALS CVODE's BDF in C is in the table too.
"""

import json
import math
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
from scipy.integrate import solve_ivp

ROOT = Path(__file__).resolve().parents[2]
REPEAT = 5


def load(name):
    return json.loads((ROOT / "models" / name).read_text())


# --------------------------------------------------------------- the models
# Each model: y0, t_end, rtol, atol, mode0, flows[mode](t, y), guards[mode] =
# [(label, g(t, y), direction, target, reset(y) or None)], timer(mode, entered,
# ticks) -> (t_next, label, target, reset) or None.


def vanderpol():
    s = load("stiff-vanderpol-relay.json")
    mu = s["parameters"]["mu"]

    def f(t, y):
        return [y[1], mu * (1 - y[0] ** 2) * y[1] - y[0]]

    return dict(
        file="stiff-vanderpol-relay.json", y0=[2.0, 0.0], t_end=s["t_end"], mode0="right",
        flows={"right": f, "left": f},
        guards={"right": [("to_left", lambda t, y: y[0], -1, "left", None)],
                "left": [("to_right", lambda t, y: y[0], 1, "right", None)]},
        timer=lambda mode, entered, ticks: None)


def buck():
    s = load("stiff-buck-converter.json")
    p = s["parameters"]
    vin, l, c, r, ron, roff, per, d = (p[k] for k in ["Vin", "L", "C", "R", "Ron", "Roff", "T", "D"])

    def flow(rs, rd):
        def f(t, y):
            va = (vin / rs - y[0]) / (1 / rs + 1 / rd)
            return [(va - y[1]) / l, (y[0] - y[1] / r) / c, 1.0]
        return f

    def restart_clock(y):
        y = y.copy(); y[2] = 0.0; return y

    return dict(
        file="stiff-buck-converter.json", y0=[0.0, 0.0, 0.0], t_end=s["t_end"], mode0="on",
        flows={"on": flow(ron, roff), "off": flow(roff, ron), "dcm": flow(roff, roff)},
        guards={"on": [("switch_off", lambda t, y: y[2] - d * per, 1, "off", None)],
                "off": [("diode_off", lambda t, y: y[0], -1, "dcm", None),
                        ("switch_on", lambda t, y: y[2] - per, 1, "on", restart_clock)],
                "dcm": [("switch_on_dcm", lambda t, y: y[2] - per, 1, "on", restart_clock)]},
        timer=lambda mode, entered, ticks: None)


def robertson():
    s = load("stiff-robertson-dosing.json")
    p = s["parameters"]

    def f(t, y):
        a, b, c = y
        return [-p["k1"] * a + p["k2"] * b * c,
                p["k1"] * a - p["k2"] * b * c - p["k3"] * b * b,
                p["k3"] * b * b]

    def dose(y):
        y = y.copy(); y[0] += p["dose"]; return y

    def timer(mode, entered, ticks):
        if mode != "dosing":
            return None
        return entered + (ticks + 1) * p["period"], "dose", "dosing", dose

    return dict(
        file="stiff-robertson-dosing.json", y0=[1.0, 0.0, 0.0], t_end=s["t_end"], mode0="dosing",
        flows={"dosing": f, "closed": f},
        guards={"dosing": [("threshold", lambda t, y: y[2] - p["threshold"], 1, "closed", None)],
                "closed": []},
        timer=timer)


def ball():
    s = load("stiff-ball-floor.json")
    p = s["parameters"]
    g, k, c = p["g"], p["k"], p["c"]

    def kick(y):
        y = y.copy(); y[1] = p["v_kick"]; return y

    def timer(mode, entered, ticks):
        return (entered + p["hold"], "kick", "air", kick) if mode == "contact" else None

    return dict(
        file="stiff-ball-floor.json", y0=[1.0, 0.0], t_end=s["t_end"], mode0="air",
        flows={"air": lambda t, y: [y[1], -g], "contact": lambda t, y: [y[1], -g - k * y[0] - c * y[1]]},
        guards={"air": [("impact", lambda t, y: y[0], -1, "contact", None)],
                "contact": [("lift_off", lambda t, y: -k * y[0] - c * y[1], -1, "air", None)]},
        timer=timer)


def simulate(model, method, rtol, atol):
    t, y, mode = 0.0, np.array(model["y0"], float), model["mode0"]
    entered, ticks = 0.0, 0
    events, nfev, njev, nlu = [], 0, 0, 0
    t_end = model["t_end"]
    while t < t_end:
        timed = model["timer"](mode, entered, ticks)
        t_stop = min(t_end, timed[0]) if timed else t_end
        guards = model["guards"][mode]
        fns = []
        for (_, g, direction, _, _) in guards:
            fn = (lambda g: lambda tt, yy: g(tt, yy))(g)
            fn.terminal, fn.direction = True, direction
            fns.append(fn)
        sol = solve_ivp(model["flows"][mode], (t, t_stop), y, method=method, rtol=rtol, atol=atol,
                        events=fns or None)
        nfev += int(sol.nfev); njev += int(sol.njev); nlu += int(sol.nlu)
        if sol.status == 1:
            hits = [(te[0], i) for i, te in enumerate(sol.t_events) if len(te)]
            t, i = min(hits)
            y = sol.y_events[i][0]
            label, _, _, target, reset = guards[i]
        else:
            t, y = t_stop, sol.y[:, -1]
            if not (timed and t_stop == timed[0]):
                break
            _, label, target, reset = timed
        if reset:
            y = reset(y)
        events.append((t, label))
        if timed and label == timed[1] and target == mode:
            ticks += 1
        else:
            mode, entered, ticks = target, t, 0
    return events, nfev, njev, nlu


def hybridsim(binary, file, method, rtol=None, atol=None):
    """The best of REPEAT runs: in this process through the Python package
    when it is installed (the first implicit run of an automaton in a
    process also differentiates its flows, once; the best run is a warm
    one), else through the command line, one process per run."""
    try:
        import hybridsim as hs
    except ImportError:
        hs = None
    if hs is not None:
        fields = {"solver__method": method}
        if rtol:
            fields.update(solver__rtol=rtol, solver__atol=atol)
        best = None
        for _ in range(REPEAT + 1):
            r = hs.run(ROOT / "models" / file, **fields)
            d = {"stats": r.stats, "events": r.events, "outcome": r.outcome}
            if best is None or d["stats"]["wall_s"] < best["stats"]["wall_s"]:
                best = d
        return best
    args = [binary, "run", str(ROOT / "models" / file), "--json", "--set", f"solver.method={method}"]
    if rtol:
        args += ["--set", f"solver.rtol={rtol}", "--set", f"solver.atol={atol}"]
    best = None
    for _ in range(REPEAT):
        # A run that stops with an error (dopri5 at its step limit) still
        # prints its document; its exit code says it did not complete.
        d = json.loads(subprocess.run(args, capture_output=True, text=True).stdout)
        if best is None or d["stats"]["wall_s"] < best["stats"]["wall_s"]:
            best = d
    return best


def cvode_runs():
    """SUNDIALS CVODE (BDF, dense, analytic Jacobian) on the same models, if
    peers/cvode/build.sh has built target/stiff_cvode (it needs Debian's
    libsundials-dev)."""
    exe = ROOT / "target" / "stiff_cvode"
    if not exe.exists():
        return {}
    out = subprocess.run([str(exe)], capture_output=True, text=True, check=True).stdout
    return {d["file"]: d for d in map(json.loads, out.splitlines())}


def main():
    binary = sys.argv[1] if len(sys.argv) > 1 else str(ROOT / "target" / "release" / "hybridsim")
    cvode = cvode_runs()
    results = {}
    for build in [vanderpol, buck, robertson, ball]:
        model = build()
        s = load(model["file"])
        rtol, atol = s["solver"]["rtol"], s["solver"]["atol"]
        ref = hybridsim(binary, model["file"], "radau5", 1e-11, atol * 1e-3)
        ref_t = [e["t"] for e in ref["events"]]
        rows = []
        for method in ["radau5", "rodas5p", "auto"]:
            d = hybridsim(binary, model["file"], method)
            st = d["stats"]
            ts = [e["t"] for e in d["events"]]
            err = max((abs(a - b) for a, b in zip(ts, ref_t)), default=float("nan")) if len(ts) == len(ref_t) else float("nan")
            rows.append((f"hybridsim {method}", st["wall_s"], st["rhs_evals"], st["jac_evals"],
                         st["lu_decompositions"], st["steps_accepted"], len(ts), err, d["outcome"]["status"]))
        if model["file"] in cvode:
            c = cvode[model["file"]]
            ts = c["events"]
            err = max((abs(a - b) for a, b in zip(ts, ref_t)), default=float("nan")) if len(ts) == len(ref_t) else float("nan")
            rows.append(("CVODE BDF (C)", c["wall_s"], c["rhs"], c["jacs"], c["setups"], c["steps"], len(ts), err,
                         "completed" if c["ok"] else "error"))
        for method in ["LSODA", "BDF", "Radau"]:
            best, out = math.inf, None
            for _ in range(2):
                c0 = time.perf_counter()
                out = simulate(model, method, rtol, atol)
                best = min(best, time.perf_counter() - c0)
            events, nfev, njev, nlu = out
            ts = [e[0] for e in events]
            err = max((abs(a - b) for a, b in zip(ts, ref_t)), default=float("nan")) if len(ts) == len(ref_t) else float("nan")
            rows.append((f"SciPy {method}", best, nfev, njev, nlu, None, len(ts), err, "completed"))
        results[model["file"]] = rows
        print(f"\n{model['file']} (rtol {rtol}, atol {atol}; {len(ref_t)} events in the reference)")
        print(f"{'method':<20}{'time':>12}{'rhs':>10}{'jac':>8}{'LU':>8}{'steps':>8}{'events':>8}{'max |dt|':>12}  outcome")
        for (name, wall, rhs, jac, lu, steps, n, err, status) in rows:
            print(f"{name:<20}{wall * 1e3:>10.3f}ms{rhs:>10}{jac:>8}{lu:>8}{steps if steps is not None else '':>8}{n:>8}{err:>12.2e}  {status}")
        best_h = min(r[1] for r in rows if r[0].startswith("hybridsim") and r[8] == "completed")
        lsoda = next(r[1] for r in rows if r[0] == "SciPy LSODA")
        print(f"fastest hybridsim method vs SciPy LSODA: {lsoda / best_h:.0f}x")
        if model["file"] in cvode:
            print(f"fastest hybridsim method vs CVODE: {cvode[model['file']]['wall_s'] / best_h:.1f}x")
    (ROOT / "target").mkdir(exist_ok=True)
    (ROOT / "target" / "scipy_stiff.json").write_text(json.dumps(results, indent=1))


if __name__ == "__main__":
    main()
