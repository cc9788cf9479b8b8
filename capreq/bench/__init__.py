"""Benchmarks, one module per benchmark; each prints a table and writes its numbers under data/bench/.

`capreq bench learn|sim|allocate|pipeline` runs them (docs/benchmarks.md); the negatives benchmark
runs as `python -m capreq.bench.negatives`.
"""

from __future__ import annotations

from capreq.bench import active, allocate, learn, negatives, sim
from capreq.bench._record import write_result

__all__ = ["active", "allocate", "learn", "negatives", "sim", "write_result"]
