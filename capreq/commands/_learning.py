"""CLI commands of the learning area: `capreq evaluate`, `capreq bench learn` and `bench negatives`.

The library loads when a command runs (each imports it inside), so `capreq --help` stays light (no
pandas).
"""

from __future__ import annotations

import json
from collections.abc import Callable
from pathlib import Path

import typer

from capreq.commands._options import seed_option


def parse_int_list(values: list[str] | None, option: str) -> list[int] | None:
    """'0,1', '0-3', '0 1' or repeated options -> sorted unique ints (None when not given)."""
    if not values:
        return None
    out: list[int] = []
    for value in values:
        for token in value.replace(",", " ").split():
            try:
                if "-" in token.strip("-"):
                    low, high = token.split("-", 1)
                    out.extend(range(int(low), int(high) + 1))
                else:
                    out.append(int(token))
            except ValueError as exc:
                raise typer.BadParameter(
                    f"{token!r} is not an integer or a range a-b", param_hint=option
                ) from exc
    return sorted(set(out))


def parse_word_list(values: list[str] | None) -> list[str] | None:
    """'a,b', 'a b' or repeated options -> words in order (None when not given)."""
    if not values:
        return None
    words = [t for v in values for t in v.replace(",", " ").split()]
    return list(dict.fromkeys(words))


def parse_float_list(values: list[str] | None, option: str) -> list[float] | None:
    """'0,0.1' or repeated options -> floats (None when not given)."""
    words = parse_word_list(values)
    if words is None:
        return None
    try:
        return [float(w) for w in words]
    except ValueError as exc:
        raise typer.BadParameter(f"not a number in {words}", param_hint=option) from exc


def evaluate_command(
    preset: str = typer.Option(
        None,
        help="'small' (cases 0,1; 2 seeds) or 'paper' (cases 0-7; 10 seeds); explicit options override it.",
    ),
    cases: list[str] = typer.Option(None, help="Cases of the paper's Table: '0,1', '0-7' (default: all)."),
    modes: list[str] = typer.Option(None, help="Training modes: 'entire,random' (default both)."),
    seeds: int = typer.Option(None, min=1, help="Number of seeds (ground-truth draws) per case (default 3)."),
    seed_start: int = seed_option(0, "First seed; seeds are seed_start .. seed_start+n-1.", "--seed-start"),
    methods: list[str] = typer.Option(
        None,
        help="'paper' (eq. 6-12), 'negatives' (also excludes invalid teams), 'naive' (cvxpy, all positives).",
    ),
    pattern_error: list[str] = typer.Option(
        None, help="Share(s) of sparsity-pattern entries to flip, e.g. '0,0.1' (default 0)."
    ),
    pattern: list[str] = typer.Option(
        None,
        help="How the learner gets its sparsity patterns: 'given' (default), 'unknown' (learned from "
        "all-True masks), 'flipped' (--flip-share of entries flipped, then repaired), 'unknown,flipped'.",
    ),
    flip_share: float = typer.Option(
        0.1, min=0.0, max=1.0, help="--pattern flipped: share of entries flipped."
    ),
    per_task: int = typer.Option(200, min=1, help="Random mode: teams drawn per task."),
    alpha_b: float = typer.Option(1.0, help="Weight of the requirements in the objective."),
    alpha_a: float = typer.Option(0.25, help="Weight of the smallest capability in the objective."),
    out: Path = typer.Option(Path("data/evaluation"), help="Output folder."),
    sampling: list[str] = typer.Option(
        None, help="Instead compare team selection: 'random,active' (error vs labelled teams per task)."
    ),
) -> None:
    """Run the computational evaluation (paper Sec. V): Parquet table, error figure, timing table."""
    if sampling:
        _evaluate_sampling(
            parse_word_list(sampling) or [], parse_int_list(cases, "--cases"), seeds, seed_start, out
        )
        return
    from capreq.experiment import PRESETS, run_evaluation

    if preset is not None and preset not in PRESETS:
        raise typer.BadParameter(
            f"unknown preset {preset!r}; known: {sorted(PRESETS)}", param_hint="--preset"
        )
    chosen = dict(PRESETS.get(preset, {"cases": list(range(8)), "seeds": [0, 1, 2]}))
    overrides = {
        "cases": parse_int_list(cases, "--cases"),
        "modes": parse_word_list(modes),
        "methods": parse_word_list(methods),
        "pattern_errors": parse_float_list(pattern_error, "--pattern-error"),
        "patterns": parse_word_list(pattern),
        "seeds": None if seeds is None else list(range(seed_start, seed_start + seeds)),
    }
    chosen.update({k: v for k, v in overrides.items() if v is not None})
    if seeds is None and seed_start:
        chosen["seeds"] = [seed_start + s for s in chosen["seeds"]]
    _, paths = run_evaluation(
        out,
        progress=lambda msg: typer.echo(msg, err=True),
        per_task=per_task,
        alpha_b=alpha_b,
        alpha_a=alpha_a,
        flip_share=flip_share,
        **chosen,
    )
    typer.echo(paths["timing"].read_text())
    for name, path in paths.items():
        typer.echo(f"wrote {name}: {path}")


def bench_learn_command(
    cases: list[str] = typer.Option(None, help="Cases to time: '0-7' (default all)."),
    naive_cases: list[str] = typer.Option(
        None, help="Cases on which the naive cvxpy formulation is also timed (default all)."
    ),
    repeats: int = typer.Option(5, min=1, help="Timed fits of the learner per case and mode."),
    naive_repeats: int = typer.Option(1, min=1, help="Timed fits of the naive formulation."),
    naive_max_rows: int = typer.Option(
        400_000, min=0, help="Skip naive runs whose training set has more rows than this."
    ),
    seed: int = seed_option(0, "Seed of the ground truth."),
    memory: bool = typer.Option(
        True, help="Measure peak memory of a case-7 entire-space run in a subprocess."
    ),
    negatives: bool = typer.Option(
        True, help="Also time use_negatives=True on the same data and report its error."
    ),
    out: Path = typer.Option(Path("data/bench/learn.json"), help="JSON output."),
) -> None:
    """Median fit time of the learner vs the naive cvxpy LP (same run), errors and peak memory."""
    from capreq.bench.learn import format_table, run_bench

    result = run_bench(
        cases=parse_int_list(cases, "--cases"),
        naive_cases=parse_int_list(naive_cases, "--naive-cases"),
        repeats=repeats,
        naive_repeats=naive_repeats,
        naive_max_rows=naive_max_rows,
        seed=seed,
        memory=memory,
        out=out,
        progress=lambda msg: typer.echo(msg, err=True),
        negatives=negatives,
    )
    typer.echo(format_table(result))
    typer.echo(f"wrote {out}")


def bench_negatives_command(
    cases: list[str] = typer.Option(None, help="Cases of the paper's Table: '0-7' (default all)."),
    seeds: int = typer.Option(5, min=1, help="Seeds per case with clean labels."),
    noise_seeds: int = typer.Option(3, min=0, help="Seeds per case with noisy labels."),
    out: Path = typer.Option(Path("data/bench/negatives"), help="Output folder."),
    case_study: Path | None = typer.Option(
        None, "--case-study", help="Instead compare the two on this config's labels (needs --labels)."
    ),
    labels: Path | None = typer.Option(None, help="The labels.parquet of --case-study."),
    plan: bool = typer.Option(False, help="With --case-study: also plan with each model."),
) -> None:
    """The paper's LP vs learning from negatives too: errors on clean and noisy labels, fit times."""
    from capreq.bench import negatives

    if case_study is not None:
        if labels is None:
            raise typer.BadParameter("--case-study needs --labels (the label stage's labels.parquet)")
        result = negatives.run_case_study_bench(case_study, labels, plan, out)
        typer.echo(json.dumps(result, indent=2, default=str))
        typer.echo(f"wrote {out / 'case_study.json'}")
        return
    df, table = negatives.run_bench(
        parse_int_list(cases, "--cases") or list(range(8)), seeds, noise_seeds, out
    )
    for noise in negatives.NOISES:
        typer.echo(f"\n### {noise} training labels\n\n{negatives.error_table(df, noise)}")
    typer.echo("\n" + negatives.summary_markdown(table))
    typer.echo(f"wrote {out / 'results.parquet'} and {out / 'summary.json'}")


def _evaluate_sampling(
    strategies: list[str], cases: list[int] | None, seeds: int | None, seed_start: int, out: Path
) -> None:
    """`capreq evaluate --sampling random,active`: the table, the figure and the Parquet file."""
    from capreq.experiment import run_sampling_evaluation

    chosen = list(range(seed_start, seed_start + (seeds or 1)))
    paths = run_sampling_evaluation(out, cases or list(range(8)), chosen, strategies)
    typer.echo(paths["markdown"].read_text())
    for name, path in paths.items():
        typer.echo(f"wrote {name}: {path}")


def bench_levels_command(
    case_study: Path | None = typer.Option(
        None,
        "--case-study",
        help="Also fit this config's labels with levels and check its plan (needs --experiment).",
    ),
    experiment: Path | None = typer.Option(None, help="The experiment folder of --case-study."),
    out: Path = typer.Option(Path("data/bench/levels.json"), help="JSON output."),
) -> None:
    """Level features vs the cumulative model: shaped truths, the paper's truths, the case study."""
    from capreq.bench.levels import format_table, run_bench

    if (case_study is None) != (experiment is None):
        raise typer.BadParameter("--case-study and --experiment go together")
    study = (case_study, experiment) if case_study is not None and experiment is not None else None
    typer.echo(format_table(run_bench(experiment=study, out=out)))
    typer.echo(f"wrote {out}")


def bench_pattern_command(
    cases: list[str] = typer.Option(None, help="Cases of the paper's Table: '0-3' (default 0-3)."),
    seeds: list[str] = typer.Option(None, help="Seeds: '0-3' (default; 0 and 1 are the ones tuned on)."),
    out: Path = typer.Option(Path("data/bench/pattern_recovery.json"), help="JSON output."),
) -> None:
    """Patterns learned from nothing: error, pattern F1, rows searched and chosen by held-out error."""
    from capreq.bench.pattern import format_table, run_bench

    chosen_cases = parse_int_list(cases, "--cases") or [0, 1, 2, 3]
    chosen_seeds = parse_int_list(seeds, "--seeds") or [0, 1, 2, 3]
    typer.echo(format_table(run_bench(tuple(chosen_cases), tuple(chosen_seeds), out=out)))
    typer.echo(f"wrote {out}")


# What this area adds to the command line (capreq.commands.register reads these tables).
COMMANDS: dict[str, Callable[..., None]] = {
    "evaluate": evaluate_command,
}
BENCH_COMMANDS: dict[str, Callable[..., None]] = {
    "learn": bench_learn_command,
    "negatives": bench_negatives_command,
    "levels": bench_levels_command,
    "pattern": bench_pattern_command,
}
