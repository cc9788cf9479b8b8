"""Configuration spaces: the team count vectors a task admits; enumerate, count and sample them."""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from capreq.errors import ConfigError


@dataclass(frozen=True)
class TeamSpace:
    """A task's configuration space: teams y in {0..max_per_type[k]}^K over the allowed types.

    Only the allowed agent types may appear, a team may be capped in size, and `required_any` holds
    groups of type indices of which a team needs at least one agent each ("at least one largebot 3"
    is the group (4,)). The empty team is never included. `from_names` builds a space from
    agent-type names.

    Parameters
    ----------
    max_per_type : tuple of int
        The most agents of each type, one entry (>= 0) per agent type.
    allowed : tuple of bool, optional
        Which agent types may appear; None (default) allows every type and is stored as all True.
    max_team_size : int, optional
        The most agents in a team (>= 1); None (default) caps only the counts per type.
    required_any : tuple of tuple of int, default ()
        Groups of agent-type indices; a team holds at least one agent of every group.

    Attributes
    ----------
    n_types : int
        Number of agent types K, the width of every team vector.

    Raises
    ------
    ConfigError
        When the fields disagree: `allowed` of another length than `max_per_type`, a negative
        limit, ``max_team_size < 1``, or a `required_any` group with no valid or no allowed type.

    Examples
    --------
    >>> import numpy as np
    >>> space = TeamSpace((2, 1), max_team_size=2)
    >>> space.enumerate().tolist()
    [[0, 1], [1, 0], [1, 1], [2, 0]]
    >>> space.count(), space.contains(np.array([[1, 1], [2, 1], [0, 0]])).tolist()
    (4, [True, False, False])
    >>> space.sample(2, np.random.default_rng(0)).shape
    (2, 2)
    >>> TeamSpace.from_names(["scout", "lifter"], 2, required_any=[["lifter"]]).count()
    6
    """

    max_per_type: tuple[int, ...]
    allowed: tuple[bool, ...] | None = None
    max_team_size: int | None = None
    required_any: tuple[tuple[int, ...], ...] = ()

    def __post_init__(self) -> None:
        """Normalise to tuples and check the fields against each other."""
        object.__setattr__(self, "max_per_type", tuple(int(n) for n in self.max_per_type))
        n_types = len(self.max_per_type)
        allowed = (True,) * n_types if self.allowed is None else tuple(map(bool, self.allowed))
        object.__setattr__(self, "allowed", allowed)
        object.__setattr__(
            self, "required_any", tuple(tuple(int(k) for k in group) for group in self.required_any)
        )
        if len(allowed) != n_types:
            raise ConfigError(f"allowed has {len(allowed)} entries, max_per_type {n_types}")
        if any(n < 0 for n in self.max_per_type):
            raise ConfigError(f"max_per_type must be >= 0, got {self.max_per_type}")
        if self.max_team_size is not None and self.max_team_size < 1:
            raise ConfigError(f"max_team_size must be >= 1, got {self.max_team_size}")
        for group in self.required_any:
            if not group or any(not 0 <= k < n_types for k in group):
                raise ConfigError(f"required_any group {group} names no valid agent type index")
            if not any(allowed[k] and self.max_per_type[k] > 0 for k in group):
                raise ConfigError(f"required_any group {group}: none of its types is allowed")

    @classmethod
    def from_names(
        cls,
        agent_types: Sequence[str],
        max_per_type: int | Sequence[int],
        *,
        allowed_types: Sequence[str] | None = None,
        max_team_size: int | None = None,
        required_any: Sequence[Sequence[str]] = (),
    ) -> TeamSpace:
        """Build a space from agent-type names, naming any unknown type.

        Parameters
        ----------
        agent_types : sequence of str
            Every agent type, in config order (the columns of the team vectors).
        max_per_type : int or sequence of int
            The most agents of each type: one limit for all, or one per type.
        allowed_types : sequence of str, optional
            The types that may appear; None (default) allows every type.
        max_team_size : int, optional
            The most agents in a team; None (default): no cap.
        required_any : sequence of sequence of str, default ()
            Groups of type names; a team holds at least one agent of every group.

        Returns
        -------
        TeamSpace

        Raises
        ------
        ConfigError
            When a name is not one of `agent_types`, or the fields disagree (see TeamSpace).
        """
        index = {name: k for k, name in enumerate(agent_types)}

        def lookup(name: str, field: str) -> int:
            if name not in index:
                raise ConfigError(f"{field}: unknown agent type {name!r}; known: {list(index)}")
            return index[name]

        limits = (
            [int(max_per_type)] * len(agent_types) if isinstance(max_per_type, int) else list(max_per_type)
        )
        allowed = None
        if allowed_types is not None:
            chosen = {lookup(n, "allowed_types") for n in allowed_types}
            allowed = tuple(k in chosen for k in range(len(agent_types)))
        groups = tuple(tuple(lookup(n, "required_any") for n in group) for group in required_any)
        return cls(tuple(limits), allowed, max_team_size, groups)

    @property
    def n_types(self) -> int:
        """Number of agent types K (the width of every team vector)."""
        return len(self.max_per_type)

    def _allowed_types(self) -> tuple[bool, ...]:
        """`allowed` as __post_init__ leaves it: a tuple (None became every type allowed)."""
        return (True,) * self.n_types if self.allowed is None else self.allowed

    def enumerate(self) -> np.ndarray:
        """All teams in the space, (n, K) int64, in lexicographic order."""
        allowed = self._allowed_types()
        free = [k for k in range(self.n_types) if allowed[k] and self.max_per_type[k] > 0]
        if not free:
            return np.zeros((0, self.n_types), dtype=np.int64)
        grids = np.indices([self.max_per_type[k] + 1 for k in free]).reshape(len(free), -1).T
        teams = np.zeros((len(grids), self.n_types), dtype=np.int64)
        teams[:, free] = grids
        return teams[self.contains(teams)]

    def contains(self, teams: np.ndarray) -> np.ndarray:
        """(n,) bool: which teams lie in the space."""
        teams = np.atleast_2d(np.asarray(teams))
        limits = np.asarray(self.max_per_type)
        ok = np.all((teams >= 0) & (teams <= limits), axis=1)
        ok &= np.all(teams[:, ~np.asarray(self.allowed)] == 0, axis=1)
        sizes = teams.sum(axis=1)
        ok &= sizes > 0
        if self.max_team_size is not None:
            ok &= sizes <= self.max_team_size
        for group in self.required_any:
            ok &= teams[:, list(group)].sum(axis=1) > 0
        return ok

    def count(self) -> int:
        """Number of teams in the space."""
        return len(self.enumerate())

    def sample(self, n: int, rng: np.random.Generator) -> np.ndarray:
        """Up to n distinct teams drawn uniformly without replacement (all of them if n >= size)."""
        teams = self.enumerate()
        if n >= len(teams):
            return teams
        chosen = np.sort(rng.choice(len(teams), size=n, replace=False))
        return teams[chosen]


def team_id(counts: Sequence[int]) -> str:
    """Stable, readable id of a team: its counts joined by '-', e.g. '0-1-0-2-1'."""
    return "-".join(str(int(c)) for c in counts)


def parse_team(text: str, n_types: int) -> tuple[int, ...]:
    """Inverse of team_id; accepts '-' or ',' separators."""
    parts = text.replace(",", "-").split("-")
    if len(parts) != n_types or not all(p.strip().isdigit() for p in parts):
        raise ValueError(
            f"team {text!r}: expected {n_types} non-negative counts like {team_id([0] * n_types)}"
        )
    return tuple(int(p) for p in parts)
