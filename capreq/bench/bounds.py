"""What each part of the type-flow bound adds, on the fleet instances: `capreq bench bounds`.

Per instance (`capreq.bench.allocate.instances`, family "fleet") the visit floor, the assignment
bound and the type-flow LP with its strengthenings added one by one: the islands alone and the
plain work rows, then the exact cut separation, then the work rows that charge agents left at home,
then the configuration columns. Each LP gets `seconds`; with enough of them the LP ends when
nothing is cut off or priced in, and its value does not depend on the machine's load ("converged"
says whether it did). The JSON records the load.
"""

from __future__ import annotations

import dataclasses
import os
import platform
from collections.abc import Sequence
from typing import Any

from capreq.allocate._bounds import FlowParts, assignment_bound, floor_parts, flow_bound
from capreq.allocate._teams import preprocess
from capreq.bench._record import write_result
from capreq.bench.allocate import instances

STEPS: dict[str, FlowParts] = {
    "islands": FlowParts(min_cuts=False, configurations=False, route_work=False),
    "+min_cuts": FlowParts(min_cuts=True, configurations=False, route_work=False),
    "+route_work": FlowParts(min_cuts=True, configurations=False, route_work=True),
    "+configurations": FlowParts(),
}


def bound_rows(sizes: Sequence[int], seeds: Sequence[int], seconds: float) -> list[dict[str, Any]]:
    """One row per fleet instance: the floors, the assignment bound, the flow bound after each step."""
    rows = []
    for m in sizes:
        for case in instances([m], max(seeds) + 1, "fleet"):
            if not case.name.startswith("fleet") or int(case.name.rsplit("_s", 1)[1]) not in seeds:
                continue
            problem = case.problem
            pre = preprocess(problem)
            energy, makespan = floor_parts(problem, pre)
            assigned = assignment_bound(problem, pre, 5.0)
            row: dict[str, Any] = {
                "instance": case.name,
                "known_objective": case.known_objective,
                "floor": problem.energy_weight * energy + problem.time_weight * makespan,
                "assignment": assigned.bound if assigned is not None else None,
            }
            for name, parts in STEPS.items():
                found = flow_bound(problem, pre, makespan, seconds, parts=parts)
                row[name] = dataclasses.asdict(found) if found is not None else None
                if found is not None:
                    row[name]["converged"] = found.seconds < 0.95 * seconds
            rows.append(row)
            print(_line(row), flush=True)
    return rows


def _line(row: dict[str, Any]) -> str:
    """One printed line: the instance and the bound after each step."""
    steps = " ".join(
        f"{name} {row[name]['bound']:.1f}{'' if row[name]['converged'] else '*'}"
        for name in STEPS
        if row[name] is not None
    )
    return f"{row['instance']}: floor {row['floor']:.1f} assignment {row['assignment']:.1f} {steps}"


def run_bench(
    sizes: Sequence[int], seeds: Sequence[int], seconds: float, out: str | os.PathLike[str]
) -> dict[str, Any]:
    """Run the bound benchmark (printing a line per instance), write its JSON and return it."""
    before = list(os.getloadavg())
    rows = bound_rows(sizes, seeds, seconds)
    meta = {
        "seconds": seconds,
        "sizes": list(sizes),
        "seeds": list(seeds),
        "load_before": before,
        "load_after": list(os.getloadavg()),
        "cpus": os.cpu_count(),
        "machine": platform.platform(),
        "note": "bounds marked converged do not depend on the load; seconds do",
    }
    result = {"meta": meta, "runs": rows}
    write_result(result, out)
    return result
