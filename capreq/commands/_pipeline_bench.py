"""Benchmarks of the Prefect pipeline: `capreq bench pipeline` and `capreq bench interrupt`.

Both start `capreq run` (and, for the pipeline bench, `capreq casestudy`, a one-task flow and
`capreq server`) as processes of their own and time them, so neither imports Prefect: they are the
library's benches (capreq/bench/pipeline.py, capreq/bench/interrupt.py) of what flows/ runs.
"""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path

import typer

from capreq.environment import prefect_environment

DEFAULT_CONFIG = Path("configs/paper_case_study.yaml")


def bench_pipeline_command(
    config: Path = typer.Option(DEFAULT_CONFIG, help="Config to benchmark (the case study)."),
    out: Path = typer.Option(Path("data/bench/pipeline.json"), help="Where to write the numbers."),
    repeats: int = typer.Option(3, min=1, help="Reruns of each kind, alternated with the library call."),
) -> None:
    """Reruns from cache against `capreq casestudy` (the rerun ratio), and where their time goes."""
    prefect_environment()  # the runs' environment: PREFECT_HOME here, offline
    from capreq.bench.pipeline import run_pipeline_bench

    run_pipeline_bench(config, out, repeats)


def bench_interrupt_command(
    out: Path = typer.Option(Path("data/bench/interrupt.json"), help="Where to write the numbers."),
    repeats: int = typer.Option(1, min=1, help="Interrupted runs (the median is reported)."),
) -> None:
    """Ctrl-C during simulate: seconds until `capreq run` and every process it started are gone."""
    prefect_environment()
    from capreq.bench.interrupt import run_interrupt_bench

    run_interrupt_bench(out, repeats)


BENCH_COMMANDS: dict[str, Callable[..., None]] = {
    "pipeline": bench_pipeline_command,
    "interrupt": bench_interrupt_command,
}
