"""The report figures: PNGs that show what was computed (colours and groups checked in the pixels)."""

from __future__ import annotations

import dataclasses
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
from PIL import Image

from capreq.allocate import AllocationProblem, AllocationResult
from capreq.errors import DataError
from capreq.model import CapabilityModel
from capreq.viz._draw import ZERO_GREY
from capreq.viz._figures import (
    _box_count,
    error_distribution,
    error_groups,
    model_boundaries,
    model_heatmaps,
    plan_map,
)
from capreq.viz._plan_scene import plan_scene
from capreq.viz._style import type_colors


def pixels(path: Path) -> np.ndarray:
    """(H, W, 3) uint8 of a PNG."""
    return np.asarray(Image.open(path).convert("RGB"))


def count_colour(image: np.ndarray, rgb: tuple[float, ...] | tuple[int, ...], tol: int = 6) -> int:
    """Pixels within `tol` of a colour (0-1 floats or 0-255 ints)."""
    target = np.array(rgb, dtype=float)
    target = target * 255 if target.max() <= 1.0 else target
    return int(np.all(np.abs(image.astype(float) - target) <= tol, axis=-1).sum())


def evaluation_frame() -> pd.DataFrame:
    rows = [
        {
            "case": c,
            "seed": s,
            "mode": m,
            "method": "paper",
            "pattern_error": 0.0,
            "error": 0.01 * (c + 1) + (0.005 if m == "random" else 0) + 0.001 * s,
        }
        for c in range(3)
        for s in range(4)
        for m in ("random", "entire")
    ]
    return pd.DataFrame(rows)


def test_error_groups_put_entire_before_random_and_name_flips() -> None:
    df = evaluation_frame()
    flipped = df.assign(pattern_error=0.1)
    labels = [label for label, _ in error_groups(pd.concat([df, flipped]))]
    assert labels == ["Entire", "Entire, 10% pattern error", "Random", "Random, 10% pattern error"]
    with pytest.raises(DataError, match="error"):
        error_groups(df.drop(columns="error"))


def test_error_distribution_draws_one_coloured_box_set_per_mode(tmp_path: Path) -> None:
    path = error_distribution(evaluation_frame(), tmp_path / "err.png")
    image = pixels(path)
    blue, orange = (31, 119, 180), (255, 127, 14)  # C0, C1 at alpha 0.7 over white

    def faded(c):
        return tuple(0.7 * np.array(c) + 0.3 * 255)

    assert count_colour(image, faded(blue), 8) > 500
    assert count_colour(image, faded(orange), 8) > 500


def test_a_series_keeps_its_colour_whichever_others_the_table_holds(tmp_path: Path) -> None:
    df = evaluation_frame()
    only_random = pixels(error_distribution(df[df["mode"] == "random"], tmp_path / "random.png"))
    blue, orange = (31, 119, 180), (255, 127, 14)
    faded = [tuple(0.7 * np.array(c) + 0.3 * 255) for c in (blue, orange)]
    assert count_colour(only_random, faded[1], 8) > 500  # Random is orange here as beside Entire
    assert count_colour(only_random, faded[0], 8) == 0


def test_the_title_counts_the_realisations_in_a_box_not_in_a_case() -> None:
    # two methods x two seeds: each box holds 2, a case and mode 4
    assert _box_count([2, 2, 2, 2]) == "2 realisations"
    assert _box_count([1, 3]) == "1-3 realisations"
    assert _box_count([1]) == "1 realisation"


def test_model_heatmaps_grey_exactly_the_entries_the_prior_fixes(tmp_path: Path) -> None:
    model = CapabilityModel(
        ("a", "b"), ("P", "M"), ("t",), np.array([[1.0, 2.0], [0.0, 3.0]]), np.array([[2.0], [1.0]])
    )
    dense = model_heatmaps(model, tmp_path / "dense.png", np.ones((2, 2), bool), np.ones((2, 1), bool))
    sparse = model_heatmaps(
        model, tmp_path / "sparse.png", np.array([[True, True], [False, True]]), np.ones((2, 1), bool)
    )
    grey_dense, grey_sparse = (count_colour(pixels(p), ZERO_GREY, 2) for p in (dense, sparse))
    assert grey_sparse > 20 * max(grey_dense, 1)  # one grey cell (A[M, a]) against text antialiasing


def test_plan_map_draws_each_agent_type_route_in_its_colour(tmp_path: Path) -> None:
    xy = np.array([[10.0, 10.0], [20.0, 20.0], [0.0, 0.0]])
    nodes = np.vstack([xy, xy[-1:]])
    travel = np.linalg.norm(nodes[:, None] - nodes[None], axis=-1)[None].repeat(2, axis=0)
    problem = AllocationProblem(
        np.ones((1, 2)),
        np.zeros((1, 2)),
        [1, 1],
        travel,
        np.ones((2, 2)),
        travel_energy=travel,
        energy_limit=[1e3, 1e3],
        agent_types=("walker", "runner"),
        task_names=("near", "far"),
    )
    result = AllocationResult(
        "optimal",
        0.0,
        0.0,
        0.0,
        0.0,
        teams=np.array([[1, 0], [0, 1]]),
        routes=[(0, [2, 0, 3]), (1, [2, 1, 3])],
        start_times=np.array([14.0, 28.0]),
        makespan=60.0,
    )
    scene = plan_scene({"locations": xy, "area_m": 30.0}, problem, result, title="t", region_m=4.0)
    image = pixels(plan_map(scene, tmp_path / "map.png"))
    palette = type_colors(("walker", "runner"))
    assert count_colour(image, palette["walker"], 30) > 100
    assert count_colour(image, palette["runner"], 30) > 100
    only_walker = plan_scene({"locations": xy}, problem, dataclasses.replace(result, routes=[(0, [2, 0, 3])]))
    image = pixels(plan_map(only_walker, tmp_path / "walker.png"))
    assert count_colour(image, palette["runner"], 30) < 20


def test_model_boundaries_show_labels_and_the_learned_corner(tmp_path: Path) -> None:

    model = CapabilityModel(
        ("a", "b"), ("P", "M"), ("both",), np.array([[1.0, 2.0], [0.0, 1.0]]), np.array([[2.0], [1.0]])
    )
    labels = pd.DataFrame(
        {"task": ["both"] * 3, "a": [2, 0, 1], "b": [0, 1, 0], "valid": [False, True, True]}
    )
    image = pixels(model_boundaries(model, labels, tmp_path / "b.png"))
    green, red, blue = (44, 160, 44), (214, 39, 40), (31, 119, 180)  # tab: green, red, blue
    assert count_colour(image, green, 10) > 100 and count_colour(image, red, 10) > 100
    assert count_colour(image, blue, 10) > 200  # the boundary
    with pytest.raises(DataError, match="no labelled team"):
        model_boundaries(model, labels.iloc[:0], tmp_path / "none.png")


def test_level_curves_and_the_inferred_pattern(tmp_path: Path) -> None:
    """A level model draws its curves; a cumulative one is refused; the pattern figure draws both masks."""
    from capreq.viz._levels import level_curves, pattern_figure_given_learned

    levels = np.array([[[0.6, 0.1, 0.0], [0.4, 0.4, 0.4]]])
    model = CapabilityModel(("relay", "radio"), ("link",), ("talk",), levels[:, :, 0], [[0.8]], levels=levels)
    assert level_curves(model, tmp_path / "curves.png").stat().st_size > 0
    with pytest.raises(DataError, match="level model"):
        level_curves(CapabilityModel(("a",), ("c",), ("t",), [[1.0]], [[1.0]]), tmp_path / "no.png")
    pattern = {
        "given": {"capability_mask": {"link": ["relay", "radio"]}, "requirement_mask": {"talk": ["link"]}},
        "learned": {"capability_mask": {"learned_0": ["relay"]}, "requirement_mask": {"talk": ["learned_0"]}},
    }
    assert pattern_figure_given_learned(pattern, tmp_path / "pattern.png").stat().st_size > 0
    with pytest.raises(DataError, match="learned"):
        pattern_figure_given_learned({"given": pattern["given"]}, tmp_path / "bad.png")
