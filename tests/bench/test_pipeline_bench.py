"""The pipeline bench's arithmetic: import times by package, the rerun ratios and the shares."""

from __future__ import annotations

from pathlib import Path

from capreq.bench.pipeline import _imports, _ratios, _result, _unexpected


def test_import_times_are_summed_by_top_level_package() -> None:
    stderr = (
        "import time: self [us] | cumulative | imported package\n"
        "import time:   1000000 |    1000000 |     prefect.settings\n"
        "import time:   2000000 |    3000000 |   prefect\n"
        "import time:    500000 |     500000 | scipy.optimize\n"
        "some other line\n"
    )
    found = _imports(stderr)
    assert found == {"total_s": 3.5, "by_package_s": {"prefect": 3.0, "scipy": 0.5}}


def test_the_ratios_are_against_the_library_call_and_the_shares_of_the_runs_own_times() -> None:
    def run(wall: float, flow: float, **stages: str) -> dict:
        return {"wall_s": wall, "flow_s": flow, "stages": {s: [status, 0.1] for s, status in stages.items()}}

    def first(wall: float, launched: float, start: float) -> dict:
        server = {"start_s": start, "launched_after_s": launched, "ready_after_s": launched + start}
        return run(wall, 1.0, learn="ran") | {"server": server}

    runs = {
        "cold run": [run(80, 70)],
        "first --only learn (server start)": [
            first(6.0, 0.1, 3.0),
            first(7.0, 0.3, 4.0),
            first(5.0, 0.2, 2.5),
        ],
        "casestudy (no Prefect)": [{"wall_s": 2.0}, {"wall_s": 2.2}, {"wall_s": 1.8}],
        "warm --only learn": [run(3.5, 1.0, learn="ran"), run(4.5, 1.2, learn="ran", simulate="ran")],
    }
    result = _result(Path("c.yaml"), runs, [3.0], {"total_s": 2.0, "by_package_s": {"prefect": 1.5}})
    assert result["rerun_ratio"] == 4.0 / 2.0 and result["first_run_ratio"] == 3.0  # medians 6.0 / 2.0
    assert result["meets_targets"]  # 2.0 <= 2 and 3.0 <= 3
    shares = result["shares"]
    assert shares["server_start_s"] == 3.0 and shares["server_start_of_first_run"] == 0.5
    assert shares["server_launched_after_s"] == 0.2 and shares["server_ready_after_s"] == 3.1
    assert shares["first_run_after_server_ready_s"] == 6.0 - 3.1
    assert shares["imports_of_warm_run"] == 0.5
    assert _unexpected("warm --only learn", runs["warm --only learn"]) == "simulate x1"
    lines = _ratios(result)
    assert (
        "rerun ratio (warm --only learn / casestudy): 2.00x" in lines
        and "first run of a session: 3.00x" in lines
    )
    assert "server launched 0.20 s after the run started, up 3.0 s later (50% of the first run)" in lines
