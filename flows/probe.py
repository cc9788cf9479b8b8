"""`python -m flows.probe`: the smallest flow (one task) on the project server, as `capreq run` uses it.

`capreq bench pipeline` times this process beside the pipeline's runs: Prefect's fixed cost on this
machine (imports, one flow run, shutdown; the server's start when none is running).
"""

from __future__ import annotations

from capreq.environment import prefect_environment
from flows.server import ProjectServer


def main() -> None:
    """Find or start the server, import Prefect meanwhile, run a one-task flow once."""
    prefect_environment()
    with ProjectServer() as server:
        from prefect import flow, task

        @task
        def one() -> int:
            return 1

        @flow
        def probe() -> int:
            return one()

        server.wait_ready()
        if probe() != 1:
            raise SystemExit("the probe flow returned the wrong value")


if __name__ == "__main__":
    main()
