"""`python -m flows.probe`: the smallest flow (one task) on a temporary server, as `capreq run` starts one.

`capreq bench pipeline` times this process beside the pipeline's runs: Prefect's fixed cost on this
machine (imports, server start-up, one flow run, shutdown).
"""

from __future__ import annotations

from capreq.environment import prefect_environment
from flows.local_server import LocalServer


def main() -> None:
    """Start the server, import Prefect meanwhile, run a one-task flow once."""
    prefect_environment()
    with LocalServer() as server:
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
