"""A sweep over 10⁴ random starts of the parking supervisor on a Dask cluster.

Each task is one `hybridsim.run_record` call (the record `hybridsim sweep`
keeps of a run), so the results equal `hybridsim.sweep` on the same
inputs, whatever the cluster. Here the cluster is a `LocalCluster` of
worker processes on this machine; book/src/python.md shows the same map on a
Slurm cluster with dask-jobqueue.

    python python/examples/dask_sweep.py --n 10000 --workers 2
"""

from __future__ import annotations

import argparse
import collections
import functools
import pathlib
import time
from typing import Any, Dict, List

import numpy as np

import hybridsim

SCENARIO = pathlib.Path(__file__).resolve().parents[2] / "models" / "parking-exact.json"


def starts(n: int, seed: int = 2026) -> List[List[float]]:
    """`n` random poses (x1, x2 in [−2, 2], θ in [−π, π])."""
    rng = np.random.default_rng(seed)
    low, high = np.array([-2.0, -2.0, -np.pi]), np.array([2.0, 2.0, np.pi])
    return (low + (high - low) * rng.random((n, 3))).tolist()


def run_on(client, scenario: str, poses: List[List[float]]) -> List[Dict[str, Any]]:
    """One task per pose on the cluster behind `client`; records in order."""
    task = functools.partial(hybridsim.run_record, scenario)
    futures = client.map(task, [{"x0": x0} for x0 in poses], pure=False)
    return client.gather(futures)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--n", type=int, default=10_000, help="number of random starts")
    parser.add_argument("--workers", type=int, default=2, help="worker processes of the LocalCluster")
    parser.add_argument("--scenario", default=str(SCENARIO))
    parser.add_argument("--compare", action="store_true", help="also run hybridsim.sweep and compare")
    args = parser.parse_args()

    from dask.distributed import Client, LocalCluster

    poses = starts(args.n)
    with LocalCluster(n_workers=args.workers, threads_per_worker=1, processes=True, dashboard_address=None) as cluster:
        with Client(cluster) as client:
            t0 = time.perf_counter()
            records = run_on(client, args.scenario, poses)
            elapsed = time.perf_counter() - t0
    by_status = collections.Counter(r["status"] for r in records)
    switches = collections.Counter(r["fields"].get("switches") for r in records)
    print(f"{len(records)} runs in {elapsed:.1f} s on {args.workers} workers ({len(records) / elapsed:.0f} runs/s)")
    print("by status:", dict(by_status))
    print("switch counts:", dict(sorted(switches.items())))
    if args.compare:
        swept = hybridsim.sweep(args.scenario, [{"path": "x0", "values": poses}])
        same = all(strip_run(a) == strip_run(b) for a, b in zip(records, swept))
        print("equal to hybridsim.sweep:", same)


def strip_run(record: Dict[str, Any]) -> Dict[str, Any]:
    """A record without its run index (a map's tasks are all run 0)."""
    return {k: v for k, v in record.items() if k != "run"}


if __name__ == "__main__":
    main()
