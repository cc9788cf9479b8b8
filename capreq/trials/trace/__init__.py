"""Trial logs: one MCAP per trial with Foxglove protobuf schemas (rerun and Foxglove open it), and back.

Topics (all in the frame ``region``; log time = trial time in ns from 0):

- ``/robots/<i>_<type>/pose`` foxglove.PoseInFrame, one per robot per step (rerun: InstancePoses3D);
- ``/robots/positions`` foxglove.PointCloud of every robot per step, coloured by agent type
  (rerun: Points3D, so ``rerun trial.mcap`` shows the robots moving);
- ``/region`` foxglove.PointCloud at t = 0 (the region outline); ``/blocks`` foxglove.PointCloud of the
  blocks still in the region by kind, at t = 0 and again whenever one is found or picked;
- ``/scene`` foxglove.SceneUpdate at t = 0 (region outline, one cube per block, for Foxglove's 3D panel),
  and a deletion whenever a block is picked;
- ``/coverage`` capreq.Coverage {time_s, share} per step (a numeric, plottable protobuf);
- ``/events`` foxglove.Log (claimed, picked, found, done, ...): name = robot, message = "kind: detail";
- MCAP metadata record ``capreq``: task, team, trial, seed, outcome, capreq version + the caller's keys.
"""

from __future__ import annotations

from capreq.trials.trace._read import read_trial_mcap, read_trial_metadata
from capreq.trials.trace._write import check_record, trial_metadata, write_trial_mcap

__all__ = [
    "check_record",
    "read_trial_mcap",
    "read_trial_metadata",
    "trial_metadata",
    "write_trial_mcap",
]
