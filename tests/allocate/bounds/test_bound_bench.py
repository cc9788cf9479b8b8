"""The bound benchmark on a small fleet instance: with exact cuts each step only adds rows or columns."""

from __future__ import annotations

from capreq.bench.bounds import STEPS, bound_rows


def test_each_step_of_the_flow_bound_holds_what_the_one_before_proved() -> None:
    (row,) = bound_rows([8], [0], 30.0)
    assert row["instance"] == "fleet8_s0"
    values = [row[name]["bound"] for name in STEPS]
    assert all(row[name]["converged"] for name in STEPS)
    # exact separation closes the LP over every connectivity cut, so later steps (more rows, more
    # columns) cannot fall below earlier ones; the islands alone may stop anywhere below
    assert values[1] >= values[0] * (1 - 1e-6)
    assert values[2] >= values[1] * (1 - 1e-6) and values[3] >= values[2] * (1 - 1e-6)
    assert values[3] <= row["known_objective"]  # a checked plan's objective is an upper bound
    assert row["floor"] <= values[0] * (1 + 1e-6)
