"""Prefect flows: the case-study pipeline, the computational evaluation, one flow per stage, deployments."""

from capreq.environment import offline_environment

# Importing the flows from Python (not through `capreq run`) is just as offline: set before Prefect loads.
offline_environment()
