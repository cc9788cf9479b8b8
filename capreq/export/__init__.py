"""Exports to other planners: the learned A, b (and the fleet) in the formats they read.

- `export_problem(problem, path, fmt)` writes a `PlannerProblem` (model and optional fleet) as
  ``itags`` (an ITAGS-style trait problem JSON), ``strata`` (STRATA's Q = A^T and Y* = b^T in an
  .npz), ``lp`` (the A y >= b block as an LP or MPS file, written by HiGHS) or ``json``
  (capreq's own model JSON with the fleet)
- `read_export(path, fmt)` and `read_itags`, `read_strata`, `read_lp`, `read_capreq` read them back
- `fleet_from_config` and `fleet_from_plan` give the fleet of an experiment or of a plan
- `check_entries` refuses A or b entries no planner can use (NaN, infinite, negative), naming
  where; `model_features` reads a model JSON's ``features`` ("levels" models go to json only)

See docs/export.md.
"""

from __future__ import annotations

from capreq.export._export import DEFAULT_NAMES, FORMATS, ExportFormat, export_problem, read_export
from capreq.export._formats import (
    model_features,
    read_capreq,
    read_itags,
    read_strata,
    write_capreq,
    write_itags,
    write_strata,
)
from capreq.export._lp import read_lp, write_lp
from capreq.export._problem import (
    FEATURES,
    PlannerProblem,
    check_entries,
    fleet_from_config,
    fleet_from_plan,
)

__all__ = [
    "DEFAULT_NAMES",
    "FEATURES",
    "FORMATS",
    "ExportFormat",
    "PlannerProblem",
    "check_entries",
    "export_problem",
    "fleet_from_config",
    "fleet_from_plan",
    "model_features",
    "read_capreq",
    "read_export",
    "read_itags",
    "read_lp",
    "read_strata",
    "write_capreq",
    "write_itags",
    "write_lp",
    "write_strata",
]
