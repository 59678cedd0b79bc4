#!/usr/bin/env python3
"""Digests of every output file of every shipped scenario, for checking
that a refactoring changes no byte: run it before and after with the two
binaries and compare the listings (`diff`).

    python3 scripts/output_digests.py target/release/hybridsim > before.txt

Each scenario of models/*.json is run with `--out` into a temporary
directory; each file's SHA-256 is printed. The wall-clock fields of
summary.json (`wall_s`) are the only bytes that differ between two runs of
one binary, so they are removed before hashing.
"""

import hashlib
import json
import pathlib
import subprocess
import sys
import tempfile

ROOT = pathlib.Path(__file__).resolve().parents[1]


def without_wall_time(value):
    if isinstance(value, dict):
        return {k: without_wall_time(v) for k, v in value.items() if k != "wall_s"}
    if isinstance(value, list):
        return [without_wall_time(v) for v in value]
    return value


def digest(path: pathlib.Path) -> str:
    data = path.read_bytes()
    if path.name == "summary.json":
        data = json.dumps(without_wall_time(json.loads(data)), sort_keys=True).encode()
    return hashlib.sha256(data).hexdigest()


def main() -> int:
    if len(sys.argv) != 2:
        print(__doc__, file=sys.stderr)
        return 2
    binary = pathlib.Path(sys.argv[1]).resolve()
    with tempfile.TemporaryDirectory() as tmp:
        for scenario in sorted((ROOT / "models").glob("*.json")):
            out = pathlib.Path(tmp) / scenario.stem
            run = subprocess.run(
                [str(binary), "run", str(scenario.relative_to(ROOT)), "--out", str(out)],
                cwd=ROOT,
                capture_output=True,
            )
            print(f"{scenario.name} exit {run.returncode}")
            for f in sorted(p for p in out.rglob("*") if p.is_file()):
                print(f"  {f.relative_to(out)} {digest(f)}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
