"""Prefect flows: the case-study pipeline, the computational evaluation, one flow per stage, deployments."""
