#!/usr/bin/env python3
"""Runs Criterion benches and prints their results as a Markdown table,
with the command, the commit and the machine: how the tables of
book/src/benchmarks.md are made.

    python3 scripts/bench_table.py automaton engine:'engine_10_guards|bouncing_ball_50'

Each argument is a bench target (`benches/NAME.rs`), optionally with a
Criterion filter after a colon and, after an `@`, the benchmark the others
are compared with (`automaton@ball50/rust`). The table gives each benchmark's mean and
its 95 % confidence interval from Criterion's own estimates
(`target/criterion/**/new/estimates.json`), and, within a group, each
benchmark's ratio to the one named after `@`, else to the group's
`rhs_only` (the cost of the right-hand side alone) where it has one, else
to the group's fastest.
"""

import json
import os
import pathlib
import platform
import subprocess
import sys

ROOT = pathlib.Path(__file__).resolve().parents[1]
CRITERION = ROOT / "target" / "criterion"
OPTIONS = ["--warm-up-time", "1", "--measurement-time", "3"]


def machine() -> str:
    model = "unknown CPU"
    try:
        for line in open("/proc/cpuinfo"):
            if line.startswith("model name"):
                model = line.split(":", 1)[1].strip()
                break
    except OSError:
        pass
    return f"{model}, {os.cpu_count()} cores, {platform.system()} {platform.release()}"


def run(target: str, pattern: str) -> list:
    started = {p: p.stat().st_mtime for p in CRITERION.rglob("new/estimates.json")} if CRITERION.exists() else {}
    cmd = ["cargo", "bench", "--bench", target, "--"] + ([pattern] if pattern else []) + OPTIONS
    subprocess.run(cmd, cwd=ROOT, check=True, stdout=subprocess.DEVNULL)
    rows = []
    for est in sorted(CRITERION.rglob("new/estimates.json")):
        if started.get(est) == est.stat().st_mtime:
            continue  # not written by this run
        bench = json.loads((est.parent / "benchmark.json").read_text())
        mean = json.loads(est.read_text())["mean"]
        rows.append((bench.get("group_id", ""), bench.get("full_id", ""), mean))
    return rows


def fmt(ns: float) -> str:
    for unit, scale in (("s", 1e9), ("ms", 1e6), ("µs", 1e3)):
        if ns >= scale:
            return f"{ns / scale:.4g} {unit}"
    return f"{ns:.4g} ns"


def main() -> int:
    if len(sys.argv) < 2:
        print(__doc__, file=sys.stderr)
        return 2
    commit = subprocess.run(["git", "rev-parse", "--short", "HEAD"], cwd=ROOT, capture_output=True, text=True).stdout.strip()
    rustc = subprocess.run(["rustc", "--version"], capture_output=True, text=True).stdout.strip()
    print(f"Measured by `python3 scripts/bench_table.py {' '.join(sys.argv[1:])}` at commit `{commit}`,")
    print(f"{rustc}, on {machine()}; Criterion with `{' '.join(OPTIONS)}`.\n")
    print("| benchmark | mean | 95 % interval | ratio |")
    print("|---|---|---|---|")
    for arg in sys.argv[1:]:
        arg, _, named = arg.partition("@")
        target, _, pattern = arg.partition(":")
        rows = run(target, pattern)
        base = {}
        for group, name, mean in rows:
            m = mean["point_estimate"]
            if named and name == named:
                base[group] = (named.rsplit("/", 1)[-1], m)
            elif named and group in base and base[group][0] == named.rsplit("/", 1)[-1]:
                continue
            elif name.endswith("/rhs_only"):
                base[group] = ("rhs_only", m)
            elif group not in base or (base[group][0] != "rhs_only" and m < base[group][1]):
                base[group] = ("fastest", m)
        for group, name, mean in rows:
            ci = mean["confidence_interval"]
            which, b = base[group]
            ratio = mean["point_estimate"] / b
            print(f"| `{name}` | {fmt(mean['point_estimate'])} | {fmt(ci['lower_bound'])} – {fmt(ci['upper_bound'])} | {ratio:.2f}× {which} |")
    return 0


if __name__ == "__main__":
    sys.exit(main())
