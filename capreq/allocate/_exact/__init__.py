"""Exact models in PuLP: the "paper" and "arc" formulations, root cuts, and what a build costs.

The "paper" model is the paper's as printed with the corrections every model has; the "arc" model
is capreq's tightened one, which the strong formulation also solves as exact windows
(capreq.allocate._decompose). The energy bound solves the arc model for energy alone; the build clock
tells whether a model can still be built in the time left.
"""

from __future__ import annotations

from capreq.allocate._exact._arc import build_arc
from capreq.allocate._exact._clock import (
    BUILD_SECONDS_PER_ARC,
    BuildTimeout,
    build_estimate,
    calibrate,
    model_arcs,
    note_build,
)
from capreq.allocate._exact._cuts import CutRounds, add_subtour_cuts
from capreq.allocate._exact._energy_bound import energy_lower_bound
from capreq.allocate._exact._model import Milp, add_agent_layer, core, edges, energy_type_rows, step
from capreq.allocate._exact._paper import build_paper
from capreq.allocate._exact._solution import milp_routes, set_start

__all__ = [
    "BUILD_SECONDS_PER_ARC",
    "BuildTimeout",
    "CutRounds",
    "Milp",
    "add_agent_layer",
    "add_subtour_cuts",
    "build_arc",
    "build_estimate",
    "build_paper",
    "calibrate",
    "core",
    "edges",
    "energy_lower_bound",
    "energy_type_rows",
    "milp_routes",
    "model_arcs",
    "note_build",
    "set_start",
    "step",
]
