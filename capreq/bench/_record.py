"""Where a benchmark's numbers go: JSON under data/bench/, stamped with when they were recorded."""

from __future__ import annotations

import datetime as dt
import os
from collections.abc import Mapping
from pathlib import Path
from typing import Any

from capreq.io import write_json


def write_result(result: Mapping[str, Any], path: str | os.PathLike[str]) -> Path:
    """Write a benchmark result as JSON with its UTC recording time (the docs quote file and date)."""
    stamp = dt.datetime.now(dt.UTC).isoformat(timespec="seconds")
    return write_json({"recorded_utc": stamp, **result}, path)
