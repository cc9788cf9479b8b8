"""The bench's background load: N CPU-burning children for the block, none after it."""

from __future__ import annotations

import pytest

from capreq.bench._load import background_load


def test_children_run_for_the_block_and_are_reaped_after() -> None:
    with background_load(2) as burners:
        assert len(burners) == 2
        assert len({p.pid for p in burners}) == 2
        assert all(p.poll() is None for p in burners)  # still burning inside the block
    assert all(p.returncode is not None for p in burners)  # stopped and reaped, not left running


def test_children_are_stopped_when_the_block_raises() -> None:
    with pytest.raises(RuntimeError, match="inside"), background_load(1) as burners:
        raise RuntimeError("inside")
    assert burners[0].returncode is not None


def test_no_load_starts_nothing_and_a_negative_load_is_refused() -> None:
    with background_load(0) as burners:
        assert burners == []
    with pytest.raises(ValueError, match="0 or more"), background_load(-1):
        pass
