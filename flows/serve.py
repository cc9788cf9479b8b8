"""Serve capreq's deployments to a Prefect server: the pipeline per config, each stage, the evaluation.

    prefect server start --host 127.0.0.1                       # terminal 1
    PREFECT_API_URL=http://127.0.0.1:4200/api capreq serve      # terminal 2 (or python flows/serve.py)
    PREFECT_API_URL=http://127.0.0.1:4200/api \\
        prefect deployment run 'capreq-pipeline/paper-case-study' --param from_stage=learn --watch

Deployment names come from the config file names (configs/paper_case_study.yaml -> paper-case-study);
each deployment carries its config (data_dir made absolute) as the `config` parameter.
"""

from __future__ import annotations

import argparse
import logging
from collections.abc import Coroutine
from pathlib import Path
from typing import TYPE_CHECKING, Any

from capreq.config import EvaluationConfig, ExperimentConfig, absolute_data_dir, load_config
from capreq.environment import prefect_environment
from capreq.errors import ConfigError

if TYPE_CHECKING:
    from prefect.deployments.runner import RunnerDeployment

logger = logging.getLogger("capreq.serve")
EVALUATION_PRESETS: dict[str, dict[str, Any]] = {
    "small": {"name": "evaluation_small", "cases": [0, 1], "seeds": [0, 1]},
    "paper": {"name": "evaluation_paper", "cases": list(range(8)), "seeds": list(range(10))},
}


def deployment_name(config_path: Path) -> str:
    """configs/paper_case_study.yaml -> 'paper-case-study'."""
    return config_path.stem.replace("_", "-").lower()


def load_configs(configs_dir: Path, data_root: Path) -> dict[str, ExperimentConfig]:
    """Every valid experiment config in a folder by deployment name (invalid ones are logged, skipped)."""
    if not configs_dir.is_dir():
        raise ConfigError(f"{configs_dir}: not a folder of YAML configs")
    found: dict[str, ExperimentConfig] = {}
    for path in sorted([*configs_dir.glob("*.yaml"), *configs_dir.glob("*.yml")]):
        try:
            found[deployment_name(path)] = absolute_data_dir(load_config(path), data_root)
        except ConfigError as exc:
            logger.warning("not serving %s: %s", path, exc)
    if not found:
        raise ConfigError(f"{configs_dir}: no valid experiment config (*.yaml)")
    return found


def build_deployments(configs_dir: Path, data_root: Path) -> list[RunnerDeployment]:
    """Pipeline + one per stage for each config, plus the evaluation presets."""
    from prefect.deployments.runner import EntrypointType

    from flows.evaluation import capreq_evaluation
    from flows.pipeline import capreq_pipeline
    from flows.stages import STAGE_FLOWS

    deployments: list[RunnerDeployment] = []
    for name, config in load_configs(configs_dir, data_root).items():
        params = {"config": config.model_dump(mode="json")}
        for flow_obj in (capreq_pipeline, *STAGE_FLOWS.values()):
            made = flow_obj.to_deployment(
                name=name,
                parameters=params,
                tags=["capreq", name],
                entrypoint_type=EntrypointType.MODULE_PATH,
                description=f"{flow_obj.name} on {config.experiment}; artifacts in {config.experiment_dir()}",
            )
            deployments.append(_built(made))
    for preset, options in EVALUATION_PRESETS.items():
        evaluation = EvaluationConfig(data_dir=(data_root / "data").resolve(), **options)
        made = capreq_evaluation.to_deployment(
            name=preset,
            parameters={"config": evaluation.model_dump(mode="json")},
            tags=["capreq", "evaluation"],
            entrypoint_type=EntrypointType.MODULE_PATH,
            description=f"computational evaluation ({preset}); results in {evaluation.out_dir()}",
        )
        deployments.append(_built(made))
    return deployments


def _built(made: RunnerDeployment | Coroutine[Any, Any, RunnerDeployment]) -> RunnerDeployment:
    """`to_deployment`'s deployment: Prefect types it deployment-or-coroutine (its async_dispatch);
    called outside an event loop, as build_deployments is, it is always the deployment."""
    from prefect.deployments.runner import RunnerDeployment

    if not isinstance(made, RunnerDeployment):
        raise TypeError("to_deployment returned a coroutine: build the deployments outside an event loop")
    return made


def serve_all(
    configs_dir: Path = Path("configs"), data_root: Path = Path("."), limit: int | None = None
) -> None:
    """Register every deployment and run their flow runs from this process until interrupted."""
    from prefect import serve

    deployments = build_deployments(Path(configs_dir), Path(data_root).resolve())
    serve(*deployments, limit=limit)


def main(argv: list[str] | None = None) -> None:
    """`python flows/serve.py [--configs DIR] [--data-root DIR]`."""
    prefect_environment()  # before Prefect is imported: offline, PREFECT_HOME in the project
    parser = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    parser.add_argument("--configs", type=Path, default=Path("configs"))
    parser.add_argument("--data-root", type=Path, default=Path("."))
    parser.add_argument("--limit", type=int, default=None, help="max concurrent flow runs")
    args = parser.parse_args(argv)
    serve_all(args.configs, args.data_root, args.limit)


if __name__ == "__main__":
    main()
