"""The routing peers of the allocation benchmark solve the same instances, costed by capreq."""

from __future__ import annotations

import importlib.util

import pytest


@pytest.mark.skipif(
    importlib.util.find_spec("ortools") is None or importlib.util.find_spec("pyvrp") is None,
    reason="the routing peers are the [bench] extra",
)
def test_peers_solve_the_same_instance_and_are_costed_by_capreq() -> None:
    from capreq.bench.allocate import peer_summary, run_peers

    table = run_peers(["tsp", "mixed_energy"], [7], 1, 1.0, ["ortools", "pyvrp"])
    assert table["checked"].all() and table["ortools_checked"].all() and table["pyvrp_checked"].all()
    tsp = table[table["family"] == "tsp"].iloc[0]
    assert tsp["ortools_exact"] and tsp["pyvrp_exact"]
    # on 7 tasks all three find the optimum; capreq proves it, so no peer can be below its bound
    for peer in ("ortools", "pyvrp"):
        assert (table[f"{peer}_objective"] >= table["bound"] * (1 - 1e-6)).all()
    summary = peer_summary(table, ["ortools", "pyvrp"])
    assert set(summary["family"]) == {"tsp", "mixed_energy"}
    with pytest.raises(ValueError, match="unknown peer"):
        run_peers(["tsp"], [5], 1, 1.0, ["gurobi"])
