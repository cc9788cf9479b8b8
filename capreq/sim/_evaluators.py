"""The plug-in seam: a user's own evaluator (Python callable or external command) replaces the simulator.

An evaluator maps (task: TaskConfig, team: dict[str, int], seed: int) to a completion time in seconds,
or None when the team did not complete. Config spelling (``sim.evaluator``):

- ``"package.module:function"``: a Python callable with exactly that signature;
- ``"cmd: ./my_sim --task {task} --team {team} --seed {seed}"``: a command (run without a shell) that
  prints one number on its last stdout line (``nan``/``none``/empty = not completed). ``{team}`` is
  the team id, e.g. ``0-1-0-2-1``; ``{kind}`` and ``{threshold}`` are also available.
"""

from __future__ import annotations

import importlib
import math
import re
import shlex
import subprocess
from collections.abc import Callable
from dataclasses import dataclass

from capreq.config import TaskConfig
from capreq.errors import ConfigError

# (task, team: agent type -> count, seed) -> completion time in seconds, or None when not completed
Evaluator = Callable[["TaskConfig", dict[str, int], int], "float | None"]
_CALLABLE = re.compile(r"^[A-Za-z_][\w.]*:[A-Za-z_]\w*$")
COMMAND_PREFIX = "cmd:"


class EvaluatorError(RuntimeError):
    """An evaluator ran but gave no usable answer (bad output, non-zero exit, timeout).

    The sweep records it as a crashed trial (its failure starts with `CRASH_PREFIX`).
    """


def load_evaluator(spec: str, timeout_s: float = 60.0) -> Evaluator:
    """Turn a config spelling (``sim.evaluator``) into an evaluator; a ConfigError names what is wrong.

    Parameters
    ----------
    spec : str
        ``"package.module:function"`` (imported now) or ``"cmd: <command template>"`` with
        ``{task} {team} {seed} {kind} {threshold}`` placeholders (see the module docstring).
    timeout_s : float, default 60.0
        Time limit of each command run.

    Returns
    -------
    Evaluator
        The function, or a `CommandEvaluator`: (task, team, seed) -> completion time or None.

    Raises
    ------
    ConfigError
        When the spelling is neither form, the command template is empty, the module cannot be
        imported or has no such callable.

    Examples
    --------
    >>> from capreq.config import TaskConfig
    >>> evaluator = load_evaluator("cmd: echo {threshold}")
    >>> evaluator
    CommandEvaluator(template='echo {threshold}', timeout_s=60.0)
    >>> evaluator(TaskConfig(name="look", kind="explore", threshold_s=60), {"scout": 1}, 0)
    60.0
    >>> load_evaluator("my_rig")
    Traceback (most recent call last):
    ...
    capreq.errors.ConfigError: sim.evaluator: 'my_rig' is neither 'module:function' nor 'cmd: <command>'
    """
    spec = spec.strip()
    if spec.startswith(COMMAND_PREFIX):
        template = spec[len(COMMAND_PREFIX) :].strip()
        if not template:
            raise ConfigError("sim.evaluator: 'cmd:' needs a command template")
        return CommandEvaluator(template, timeout_s)
    if not _CALLABLE.match(spec):
        raise ConfigError(f"sim.evaluator: {spec!r} is neither 'module:function' nor 'cmd: <command>'")
    module_name, func_name = spec.split(":")
    try:
        module = importlib.import_module(module_name)
    except ImportError as exc:
        raise ConfigError(f"sim.evaluator: cannot import module {module_name!r}: {exc}") from exc
    func = getattr(module, func_name, None)
    if not callable(func):
        raise ConfigError(f"sim.evaluator: {module_name} has no callable {func_name!r}")
    return func


@dataclass(frozen=True)
class CommandEvaluator:
    """Runs an external command per trial and parses the completion time it prints.

    The template is split like a shell would (but run without one) and each part formatted with
    task, kind, team (the team id), seed and threshold. The last line of stdout is the completion
    time; "nan", "none", "null", "inf" or nothing means not completed.

    Parameters
    ----------
    template : str
        The command, e.g. ``"./my_sim --task {task} --team {team} --seed {seed}"``.
    timeout_s : float, default 60.0
        Time limit of each run.

    Raises
    ------
    ConfigError
        (on call) When the template names an unknown placeholder.
    EvaluatorError
        (on call) When the command times out, cannot start, exits non-zero or prints no time.

    Examples
    --------
    >>> from capreq.config import TaskConfig
    >>> look = TaskConfig(name="look", kind="explore", threshold_s=60)
    >>> CommandEvaluator("echo {seed}")(look, {"scout": 2, "lifter": 1}, 42)
    42.0
    >>> CommandEvaluator("echo none")(look, {"scout": 2, "lifter": 1}, 42) is None
    True
    """

    template: str
    timeout_s: float = 60.0

    def __call__(self, task: TaskConfig, team: dict[str, int], seed: int) -> float | None:
        """Run the command for one trial; None when it reports not completed."""
        team_text = "-".join(str(int(n)) for n in team.values())
        try:
            argv = [
                part.format(
                    task=task.name, kind=task.kind, team=team_text, seed=seed, threshold=task.threshold_s
                )
                for part in shlex.split(self.template)
            ]
        except (KeyError, IndexError, ValueError) as exc:
            raise ConfigError(f"sim.evaluator: bad command template {self.template!r}: {exc}") from exc
        try:
            done = subprocess.run(argv, capture_output=True, text=True, timeout=self.timeout_s, check=False)
        except subprocess.TimeoutExpired as exc:
            raise EvaluatorError(f"evaluator command timed out after {self.timeout_s:g} s") from exc
        except OSError as exc:
            raise EvaluatorError(f"evaluator command {argv[0]!r} could not start: {exc}") from exc
        if done.returncode != 0:
            tail = done.stderr.strip().splitlines()[-1:] or [""]
            raise EvaluatorError(f"evaluator command exited {done.returncode}: {tail[0]}")
        lines = done.stdout.strip().splitlines()
        return parse_time(lines[-1] if lines else "")


def parse_time(text: str) -> float | None:
    """A printed completion time: a non-negative number, or nan/none/empty for not completed."""
    text = text.strip()
    if text.lower() in ("", "nan", "none", "null", "inf"):
        return None
    try:
        value = float(text)
    except ValueError as exc:
        raise EvaluatorError(f"evaluator printed {text!r}, not a completion time") from exc
    return check_time(value)


def check_time(value: float | None) -> float | None:
    """Validate an evaluator's answer: None/NaN/inf = not completed; negative is an error."""
    if value is None:
        return None
    try:
        value = float(value)
    except (TypeError, ValueError) as exc:
        raise EvaluatorError(f"evaluator returned {value!r}, not a number or None") from exc
    if math.isnan(value) or math.isinf(value):
        return None
    if value < 0:
        raise EvaluatorError(f"evaluator returned a negative completion time {value}")
    return value
