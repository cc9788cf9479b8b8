"""Scale-out: the simulate stage on a real `dask scheduler` + two `dask worker`s on 127.0.0.1."""

from __future__ import annotations

import os
import subprocess
import sys
from collections.abc import Iterator
from pathlib import Path

import pandas as pd
import pytest

from capreq.config import apply_overrides
from capreq.pipeline._stages import artifact_path
from tests.helpers import free_port, stop, tiny_config

pytestmark = pytest.mark.integration
BIN = Path(sys.executable).parent


@pytest.fixture()
def dask_cluster(tmp_path: Path) -> Iterator[str]:
    """A scheduler and two single-threaded workers on 127.0.0.1, no dashboards; yields the address."""
    port = free_port()
    address = f"tcp://127.0.0.1:{port}"
    env = {**os.environ, "DASK_DISTRIBUTED__LOGGING__DISTRIBUTED": "warning"}
    logs = (tmp_path / "dask.log").open("wb")
    procs = [
        subprocess.Popen(
            [str(BIN / "dask"), "scheduler", "--host", "127.0.0.1", "--port", str(port), "--no-dashboard"],
            env=env,
            stdout=logs,
            stderr=logs,
            start_new_session=True,
        )
    ]
    try:
        for _ in range(2):
            procs.append(
                subprocess.Popen(
                    [
                        str(BIN / "dask"),
                        "worker",
                        address,
                        "--nthreads",
                        "1",
                        "--nworkers",
                        "1",
                        "--host",
                        "127.0.0.1",
                        "--no-dashboard",
                        "--local-directory",
                        str(tmp_path / "dask"),
                    ],
                    env=env,
                    stdout=logs,
                    stderr=logs,
                    start_new_session=True,
                )
            )
        from distributed import Client

        with Client(address, timeout=60) as client:
            client.wait_for_workers(2, timeout=60)
        yield address
    finally:
        for proc in reversed(procs):
            stop(proc)
        logs.close()


def test_simulate_on_a_dask_cluster_matches_the_default_runner(
    tmp_path: Path, prefect_harness: None, dask_cluster: str
) -> None:
    from flows.stages import simulate_flow
    from tasks.sample import sample
    from tasks.simulate import simulate

    base = apply_overrides(tiny_config(tmp_path / "threads"), {"sim.trials": 3})
    sample.fn(base, str(base.experiment_dir()), {})
    simulate.fn(base, str(base.experiment_dir()), {})  # the default runner: threads, no Prefect
    expected = pd.read_parquet(artifact_path(base.experiment_dir(), "trials"))

    on_dask = apply_overrides(
        base,
        {
            "data_dir": str(tmp_path / "dask"),
            "runner": {"kind": "dask", "address": dask_cluster, "workers": 2},
        },
    )
    sample.fn(on_dask, str(on_dask.experiment_dir()), {})
    row = simulate_flow(on_dask)
    assert row["status"] == "ran"
    got = pd.read_parquet(artifact_path(on_dask.experiment_dir(), "trials"))
    pd.testing.assert_frame_equal(got, expected)

    from distributed import Client

    with Client(dask_cluster, timeout=30) as client:
        # The batches really ran on the cluster: each worker process ran at least one of them.
        done = client.run(
            lambda dask_worker: len(dask_worker.data) + len(dask_worker.state.log), on_error="return"
        )
    assert len(done) == 2 and all(isinstance(v, int) and v > 0 for v in done.values())


def test_simulate_on_prefect_process_pool_matches_the_default_runner(
    tmp_path: Path, prefect_harness: None
) -> None:
    from flows.stages import simulate_flow
    from tasks.sample import sample
    from tasks.simulate import simulate

    base = apply_overrides(tiny_config(tmp_path / "threads"), {"sim.trials": 3})
    sample.fn(base, str(base.experiment_dir()), {})
    simulate.fn(base, str(base.experiment_dir()), {})
    pooled = apply_overrides(
        base,
        {
            "data_dir": str(tmp_path / "pool"),
            "runner": {"kind": "processes", "workers": 2, "batches_per_worker": 1},
        },
    )
    sample.fn(pooled, str(pooled.experiment_dir()), {})
    assert simulate_flow(pooled)["status"] == "ran"
    pd.testing.assert_frame_equal(
        pd.read_parquet(artifact_path(pooled.experiment_dir(), "trials")),
        pd.read_parquet(artifact_path(base.experiment_dir(), "trials")),
    )
    threads_again = apply_overrides(pooled, {"runner": {"kind": "threads"}})
    assert simulate_flow(threads_again)["status"] == "cached"  # the runner is no part of the cache key


def test_a_local_cluster_opens_no_dashboard_unless_asked(monkeypatch: pytest.MonkeyPatch) -> None:
    import urllib.error
    import urllib.request

    from distributed import LocalCluster

    from capreq.config import RunnerConfig
    from tasks.runners import DASK_DASHBOARD_ENV, local_cluster_kwargs, runner_label

    monkeypatch.delenv(DASK_DASHBOARD_ENV, raising=False)
    monkeypatch.delenv("CAPREQ_DASK_ADDRESS", raising=False)
    runner = RunnerConfig(kind="dask", workers=2)
    with LocalCluster(**{**local_cluster_kwargs(runner), "n_workers": 0}) as cluster:
        port = cluster.scheduler.services["dashboard"].port  # the scheduler's HTTP server, whatever it serves
        assert port != 8787
        with pytest.raises(urllib.error.HTTPError, match="404"):
            urllib.request.urlopen(f"http://127.0.0.1:{port}/status", timeout=10)
        assert runner_label(runner, cluster.scheduler_address).startswith(
            f"dask, scheduler {cluster.scheduler_address} (local cluster of 2 workers)"
        )
    monkeypatch.setenv(DASK_DASHBOARD_ENV, "127.0.0.1:0")
    assert local_cluster_kwargs(runner)["scheduler_kwargs"] == {"dashboard": True}
