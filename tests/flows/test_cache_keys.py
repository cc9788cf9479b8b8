"""The stage cache keys and records found without Prefect are Prefect's own (tasks.cache_keys)."""

from __future__ import annotations

import inspect
from datetime import UTC, datetime, timedelta
from pathlib import Path
from types import SimpleNamespace

import pytest

from capreq.pipeline import STAGES, StagePlan, current_digests, stage_spec
from tasks.cache_keys import cached_result, check_cache, prefect_hash, stage_cache_key, task_source
from tests.helpers import tiny_config


@pytest.mark.parametrize("stage", STAGES)
def test_each_stage_key_is_the_one_prefect_computes(stage: str, tmp_path: Path) -> None:
    from tasks import STAGE_TASKS
    from tasks.common import stage_policy

    task = STAGE_TASKS[stage]
    assert task_source(stage) == inspect.getsource(task.fn) == task.source_code
    config = tiny_config(tmp_path)
    exp_dir = str(config.experiment_dir())
    inputs = current_digests(exp_dir, stage_spec(stage).reads)
    inputs = {name: f"digest-of-{name}" for name in inputs}  # as if the artifacts were on disk
    parameters = {"config": config, "exp_dir": exp_dir, "inputs": inputs}
    prefect_key = stage_policy(stage).compute_key(SimpleNamespace(task=task), parameters, {})
    assert stage_cache_key(config, exp_dir, stage, inputs) == prefect_key
    other = stage_cache_key(config, exp_dir, stage, {**inputs, "x": None})
    assert other != prefect_key  # the inputs are in the key


def test_the_hash_is_prefects_for_json_values_and_declines_the_rest() -> None:
    from prefect.utilities.hashing import hash_objects

    for value in ({"a": [1, 2.5, None, "x"], "b": {"c": True}}, "source", [{"k": "v"}]):
        assert prefect_hash(value) == hash_objects(value)
    assert prefect_hash((1, 2)) is None and prefect_hash({1: "a"}) is None and prefect_hash(object()) is None


def test_a_record_prefect_wrote_is_read_back_and_an_expired_or_foreign_one_is_not(tmp_path: Path) -> None:
    from prefect.filesystems import LocalFileSystem
    from prefect.results import ResultStore
    from prefect.serializers import JSONSerializer, PickleSerializer

    result = {"stage": "label", "paths": {}, "digests": {"labels": "abc"}}
    storage = LocalFileSystem(basepath=str(tmp_path / ".cache"))
    ResultStore(result_storage=storage, serializer=PickleSerializer()).write(obj=result, key="k1")
    assert cached_result(tmp_path, "k1") == result
    past = datetime.now(UTC) - timedelta(days=1)
    ResultStore(result_storage=storage, serializer=PickleSerializer()).write(result, "old", expiration=past)
    assert cached_result(tmp_path, "old") is None
    ResultStore(result_storage=storage, serializer=JSONSerializer()).write(obj=result, key="json")
    assert cached_result(tmp_path, "json") is None  # not the tasks' serializer: Prefect decides
    assert cached_result(tmp_path, "missing") is None
    (tmp_path / ".cache" / "junk").write_text("{not json")
    assert cached_result(tmp_path, "junk") is None


def test_the_check_stops_at_the_first_stage_that_must_run(tmp_path: Path) -> None:
    config = tiny_config(tmp_path)
    exp_dir = config.experiment_dir()
    plans = [StagePlan("sample", "cache"), StagePlan("simulate", "cache"), StagePlan("label", "skip", "-")]
    checks = check_cache(config, exp_dir, plans)
    assert list(checks) == ["sample"] and not checks["sample"].hit  # nothing on disk yet
    forced = check_cache(config, exp_dir, [StagePlan("sample", "force", "--from sample"), *plans[1:]])
    assert list(forced) == ["sample"] and forced["sample"].why == "--from sample"
