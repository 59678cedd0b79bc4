#!/usr/bin/env python3
"""Checks the workspace's layering (issue 23): no import cycle between the
modules of any crate, and no crate naming a crate above it.

    python3 scripts/check_layers.py

A module's imports are the `crate::m` paths (and, inside a module
directory, `super::m` paths) its files name outside comments; module `a`
depends on `b` if any file of `a` names `b`. Cargo already refuses a cycle
between crates; the second check catches a crate that names one above it
through a path its manifest would not even allow, for a clear message.
"""

import pathlib
import re
import sys

ROOT = pathlib.Path(__file__).resolve().parents[1]
# The layers, lowest first: a crate may name only crates before it.
LAYERS = ["hybridsim", "hybridsim_io", "hybridsim_models", "hybridsim_hlm1999", "hybridsim_fmi", "hybridsim_cli"]
CRATES = {
    "hybridsim": ROOT / "crates/hybridsim/src",
    "hybridsim_io": ROOT / "crates/hybridsim-io/src",
    "hybridsim_models": ROOT / "crates/hybridsim-models/src",
    "hybridsim_hlm1999": ROOT / "crates/hybridsim-hlm1999/src",
    "hybridsim_fmi": ROOT / "crates/hybridsim-fmi/src",
    "hybridsim_cli": ROOT / "src",
}
# Crates of one layer that may not name each other.
MODEL_CRATES = ["hybridsim_models", "hybridsim_hlm1999", "hybridsim_fmi"]
PEERS = {(a, b) for a in MODEL_CRATES for b in MODEL_CRATES if a != b}


def code(text: str) -> str:
    """The text without comments (line and doc comments)."""
    return "\n".join(line.split("//", 1)[0] for line in text.splitlines())


def top_module(src: pathlib.Path, file: pathlib.Path) -> str:
    rel = file.relative_to(src)
    first = rel.parts[0]
    return first[:-3] if first.endswith(".rs") else first


def main() -> int:
    failures = []
    for crate, src in CRATES.items():
        graph: dict[str, set[str]] = {}
        modules = {top_module(src, f) for f in src.rglob("*.rs")} - {"lib", "main"}
        # Items the crate root re-exports (`pub use error::Error;`): a path
        # `crate::Error` names the module `error`.
        reexports: dict[str, str] = {}
        lib = src / "lib.rs"
        if lib.exists():
            for module, items in re.findall(r"pub use (\w+)::\{?([\w\s,]*)\}?;", code(lib.read_text())):
                if module in modules:
                    for item in re.findall(r"\w+", items):
                        reexports[item] = module
        for f in src.rglob("*.rs"):
            m = top_module(src, f)
            text = code(f.read_text())
            deps = graph.setdefault(m, set())
            # `super::` names the crate root in a top-level module's file
            # (`src/m.rs`, `src/m/mod.rs`).
            rel = f.relative_to(src).parts
            roots = ["crate"] + (["super"] if len(rel) == 1 or rel[1:] == ("mod.rs",) else [])
            root = "(?:" + "|".join(roots) + ")"
            for name in re.findall(rf"\b{root}::(\w+)", text):
                name = reexports.get(name, name)
                if name in modules and name != m:
                    deps.add(name)
            # `use crate::{a, b::c}` groups.
            for group in re.findall(rf"\b{root}::\{{([^}}]*)\}}", text):
                for name in re.findall(r"(?:^|,)\s*(\w+)", group):
                    if name in modules and name != m:
                        deps.add(name)
            for other in LAYERS:
                if other == crate or not re.search(rf"\b{other}::", text):
                    continue
                if LAYERS.index(other) > LAYERS.index(crate) or (crate, other) in PEERS:
                    failures.append(f"{f.relative_to(ROOT)}: crate {crate} names {other}, which is above it")
        # Cycles: depth-first search over the module graph (lib/main excluded).
        graph.pop("lib", None)
        graph.pop("main", None)
        state: dict[str, int] = {}
        stack: list[str] = []

        def visit(m: str) -> None:
            state[m] = 1
            stack.append(m)
            for d in sorted(graph.get(m, ())):
                if state.get(d) == 1:
                    cycle = stack[stack.index(d):] + [d]
                    failures.append(f"crate {crate}: import cycle " + " -> ".join(cycle))
                elif d not in state:
                    visit(d)
            stack.pop()
            state[m] = 2

        for m in sorted(graph):
            if m not in state:
                visit(m)
    for f in failures:
        print(f, file=sys.stderr)
    if not failures:
        print("layers: no upward arrow between crates, no import cycle inside any crate")
    return 1 if failures else 0


if __name__ == "__main__":
    sys.exit(main())
