"""hybridsim against FMPy (SUNDIALS CVode, its default Model Exchange
solver) on each test FMU of tests/fmu, FMI 2.0 and 3.0: the same FMU, the
same relative tolerance (1e-8), the same end time, outputs every 0.01 in
both; best of 5 wall-clock runs each, in one process.

Two figures per FMU. *Cold*: each run opens the FMU anew — hybridsim gets
a fresh copy of the file each time (so its per-process cache of opened
FMUs misses), FMPy's `simulate_fmu(path)` extracts it each time. *Warm*:
the FMU already open — hybridsim's cache hit, FMPy given the extracted
directory and the parsed model description.

    python python/benchmarks/fmu_vs_fmpy.py

Prints a Markdown table: the times and FMPy's over hybridsim's (the
issue's goal is at least 10)."""

import pathlib
import platform
import shutil
import subprocess
import sys
import tempfile
import time

import fmpy

import hybridsim

ROOT = pathlib.Path(__file__).resolve().parents[2]
CASES = [("ball", 2.0), ("stair", 5.5), ("vanderpol", 10.0), ("iteration", 2.0), ("terminate", 2.0)]
RTOL = 1e-8
DT = 0.01


def best(f, n=5):
    times = []
    for _ in range(n):
        t0 = time.perf_counter()
        f()
        times.append(time.perf_counter() - t0)
    return min(times)


def main():
    with tempfile.TemporaryDirectory() as d:
        subprocess.run([sys.executable, str(ROOT / "scripts" / "build_test_fmus.py"), d], check=True, capture_output=True)
        print(f"Machine: {platform.machine()}, {platform.system()}; fmpy {fmpy.__version__}; rtol {RTOL}, output every {DT}")
        print()
        print("| FMU | FMI | cold: hybridsim (ms) | cold: FMPy (ms) | ratio | warm: hybridsim (ms) | warm: FMPy (ms) | ratio |")
        print("|---|---|---|---|---|---|---|---|")
        copies = pathlib.Path(d) / "copies"
        copies.mkdir()
        for name, t_end in CASES:
            for version in (2, 3):
                path = str(pathlib.Path(d) / f"{name}-fmi{version}.fmu")
                doc = {
                    "model": "fmu",
                    "fmu": path,
                    "t_end": t_end,
                    "solver": {"rtol": RTOL, "atol": RTOL * 1e-2},
                    "output": {"dt": DT, "steps": False},
                }
                fresh = iter(range(10**6))

                def ours_cold():
                    copy = copies / f"{name}-{version}-{next(fresh)}.fmu"
                    shutil.copy(path, copy)
                    hybridsim.run(dict(doc, fmu=str(copy)))

                args = dict(fmi_type="ModelExchange", stop_time=t_end, relative_tolerance=RTOL, output_interval=DT)
                cold = (best(ours_cold), best(lambda: fmpy.simulate_fmu(path, **args)))
                unzipped = fmpy.extract(path)
                md = fmpy.read_model_description(unzipped)
                hybridsim.run(doc)
                warm = (
                    best(lambda: hybridsim.run(doc)),
                    best(lambda: fmpy.simulate_fmu(unzipped, model_description=md, **args)),
                )
                shutil.rmtree(unzipped, ignore_errors=True)
                cells = []
                for ours, theirs in (cold, warm):
                    cells += [f"{ours * 1e3:.2f}", f"{theirs * 1e3:.2f}", f"{theirs / ours:.1f}"]
                print(f"| {name} | {version}.0 | " + " | ".join(cells) + " |")


def agreement():
    """Per test FMU, how far hybridsim's events (or, without events, its
    trajectory on FMPy's output grid) are from FMPy's, at rtol 1e-8 in
    FMPy and 1e-10 in hybridsim."""
    import numpy as np

    with tempfile.TemporaryDirectory() as d:
        subprocess.run([sys.executable, str(ROOT / "scripts" / "build_test_fmus.py"), d], check=True, capture_output=True)
        print()
        print("| FMU | FMI | events (hybridsim, FMPy) | largest difference |")
        print("|---|---|---|---|")
        watch = {"ball": "v", "stair": "counter", "iteration": "d", "terminate": None, "vanderpol": None}
        for name, t_end in CASES:
            for version in (2, 3):
                path = str(pathlib.Path(d) / f"{name}-fmi{version}.fmu")
                r = hybridsim.run(
                    {"model": "fmu", "fmu": path, "t_end": t_end, "solver": {"rtol": 1e-10, "atol": 1e-12}}
                )
                other = fmpy.simulate_fmu(
                    path, fmi_type="ModelExchange", stop_time=t_end, relative_tolerance=1e-8, output_interval=0.01
                )
                mine = [e["t"] for e in r.events]
                if name == "vanderpol":
                    grid = sorted(set(float(t) for t in other["time"]))
                    on_grid = hybridsim.run(
                        {"model": "fmu", "fmu": path, "t_end": t_end, "solver": {"rtol": 1e-10, "atol": 1e-12},
                         "output": {"t_eval": grid, "steps": False}}
                    )
                    diff = np.max(np.abs(on_grid.y[:, 0] - np.interp(on_grid.t, other["time"], other["x"])))
                    print(f"| {name} | {version}.0 | none | x on FMPy's grid: {diff:.1e} |")
                    continue
                if watch[name] is None:
                    theirs = [other["time"][-1]]
                    mine = [r.outcome["t"]]
                else:
                    t, x = other["time"], other[watch[name]]
                    theirs = [t[k] for k in range(1, len(t)) if t[k] == t[k - 1] and x[k] != x[k - 1]]
                n = f"{len(mine)}, {len(theirs)}"
                diff = max(abs(a - b) for a, b in zip(mine, theirs)) if len(mine) == len(theirs) else float("nan")
                print(f"| {name} | {version}.0 | {n} | {diff:.1e} s |")


if __name__ == "__main__":
    agreement()
    main()
