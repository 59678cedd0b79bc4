"""The Dask example on a LocalCluster of 2 worker processes: 200 runs equal
`hybridsim.sweep` on the same inputs."""

import importlib.util
import pathlib

import pytest

import hybridsim

distributed = pytest.importorskip("dask.distributed")

EXAMPLE = pathlib.Path(__file__).resolve().parents[1] / "examples" / "dask_sweep.py"


def load_example():
    spec = importlib.util.spec_from_file_location("dask_sweep", EXAMPLE)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def test_a_dask_map_of_run_record_equals_the_sweep():
    example = load_example()
    poses = example.starts(200, seed=7)
    scenario = str(example.SCENARIO)
    with distributed.LocalCluster(
        n_workers=2, threads_per_worker=1, processes=True, dashboard_address=None
    ) as cluster, distributed.Client(cluster) as client:
        assert len(client.scheduler_info()["workers"]) == 2
        records = example.run_on(client, scenario, poses)
    swept = hybridsim.sweep(scenario, [{"path": "x0", "values": poses}], jobs=2)
    assert len(records) == len(swept) == 200
    assert [r["set"]["x0"] for r in records] == poses
    for mapped, reference in zip(records, swept):
        assert example.strip_run(mapped) == example.strip_run(reference)
    assert all(r["status"] == "completed" for r in records)
