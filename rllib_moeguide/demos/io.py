"""Reading, checking, thinning and writing state-only demonstrations.

File formats (chosen by extension):

``.npz``
    One 2-D float array ``(T_i, obs_dim)`` per episode. Episodes are taken in natural
    key order (``episode_2`` before ``episode_10``); ``np.savez(f, *episodes)`` (keys
    ``arr_0``, ``arr_1``, ...) and ``np.savez(f, episode_0=..., episode_1=...)`` both work.
``.csv`` / ``.parquet``
    One row per state, columns ``episode``, ``step``, ``obs_0`` ... ``obs_{d-1}``.
    Rows are ordered by ``(episode, step)``; step numbers may have holes (a demonstration
    recorded every 5th step is fine). An empty CSV field is a missing feature (NaN).

NaN anywhere in a state means "feature not observed"; inf is an error.

Thinning (the paper's demonstration sparsity):

``gap = g`` keeps states ``0, g, 2g, ...`` of every episode, i.e. it skips ``G = g - 1``
states between two kept ones. The paper's main runs record "states every five steps"
(``gap=5``); its ablation names ``l10_g4`` (Fig. 6 / Table 7: 10 episodes, G = 4) and
``l10_s5`` (Table 13: 10 episodes, every 5th state) are the same setting:
``load_demos(path, num_demos=10, gap=5)``. Likewise ``l1_g9 = l1_s10 -> gap=10``,
``l10_g14 = l10_s15 -> gap=15``, ``l1_g19 = l1_s20 -> gap=20``, ``l10_g24 = l10_s25 -> gap=25``.
``gap`` applies to the rows stored in the file, so a file that was already recorded
every 5th step and loaded with ``gap=2`` holds every 10th step.
"""

from __future__ import annotations

import json
import os
import re
from collections.abc import Iterable, Sequence
from dataclasses import dataclass, field
from typing import Union

import numpy as np

from rllib_moeguide.checks import is_int, is_number
from rllib_moeguide.demos.formats import (
    DEMO_EXTENSIONS,
    MINARI_PREFIX,
    DemoFormatError,
    extension,
    read_file,
    read_minari,
    stack_episodes,
)

__all__ = [
    "Demonstrations",
    "DemoFormatError",
    "DemoSource",
    "resolve_demos",
    "load_demos",
    "read_provenance",
    "DEMO_EXTENSIONS",
    "gap_from_paper_name",
]

SHIPPED_PREFIX = "shipped:"

PathLike = Union[str, "os.PathLike[str]"]


@dataclass(frozen=True)
class Demonstrations:
    """State-only demonstrations: all states in one array, plus episode boundaries.

    Attributes:
        states: ``(num_states, obs_dim)`` float32; NaN marks a missing feature.
        episode_lengths: ``(num_episodes,)`` int64, number of states of each episode.
        source: Where the states came from (file path or description), for messages.
        unobserved: Feature indices declared never observed (:meth:`hide`): NaN in every state, and
            allowed to be (an all-NaN feature is otherwise an error of the data).
        frame_spacing: Env steps between two consecutive states of an episode: 1 for a file of every step (``.npz``,
            Minari), the common step of a CSV/Parquet file's ``step`` column (a file recorded every 5th step: 5),
            times the gap after :meth:`thin`; None when a file's step numbers are not evenly spaced. Frame stacking
            (:mod:`rllib_moeguide.demos.stacking`) pairs states a multiple of it apart.
    """

    states: np.ndarray
    episode_lengths: np.ndarray
    source: str = "<array>"
    unobserved: tuple[int, ...] = ()
    frame_spacing: int | None = 1
    _starts: np.ndarray = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        states = np.asarray(self.states, dtype=np.float32)
        lengths = np.asarray(self.episode_lengths, dtype=np.int64)
        if states.ndim != 2:
            raise DemoFormatError(f"{self.source}: states must be 2-D (num_states, obs_dim), got shape {states.shape}")
        if lengths.ndim != 1 or (lengths < 0).any() or lengths.sum() != len(states):
            raise DemoFormatError(
                f"{self.source}: episode_lengths {lengths.tolist()[:10]} must be >= 0 and sum to the "
                f"number of states ({len(states)})"
            )
        unobserved = tuple(sorted({int(i) for i in self.unobserved}))
        if unobserved and not 0 <= unobserved[0] <= unobserved[-1] < states.shape[1]:
            raise DemoFormatError(
                f"{self.source}: unobserved features {list(unobserved)} out of range for {states.shape[1]} features"
            )
        object.__setattr__(self, "states", states)
        object.__setattr__(self, "episode_lengths", lengths)
        object.__setattr__(self, "unobserved", unobserved)
        object.__setattr__(self, "_starts", np.concatenate([[0], np.cumsum(lengths)[:-1]]).astype(np.int64))

    # ---------------------------------------------------------------- construction
    @classmethod
    def from_episodes(cls, episodes: Sequence[np.ndarray], source: str = "<array>") -> Demonstrations:
        """Build from a list of ``(T_i, obs_dim)`` arrays, checking them like a file."""
        return cls(*stack_episodes([(f"episode {i}", ep) for i, ep in enumerate(episodes)], source), source=source)

    # ---------------------------------------------------------------- views
    @property
    def obs_dim(self) -> int:
        return int(self.states.shape[1])

    @property
    def num_episodes(self) -> int:
        return int(len(self.episode_lengths))

    @property
    def episode_starts(self) -> np.ndarray:
        """Index of each episode's first state in :attr:`states`, ``(num_episodes,)``."""
        return self._starts

    def __len__(self) -> int:
        return int(len(self.states))

    def episode(self, i: int) -> np.ndarray:
        """States of episode ``i``, ``(T_i, obs_dim)`` (a view)."""
        if not -self.num_episodes <= i < self.num_episodes:
            raise IndexError(f"episode {i} out of range for {self.num_episodes} episode(s)")
        i %= self.num_episodes
        start = self._starts[i]
        return self.states[start : start + self.episode_lengths[i]]

    def episodes(self) -> list[np.ndarray]:
        return [self.episode(i) for i in range(self.num_episodes)]

    @property
    def missing_fraction(self) -> np.ndarray:
        """Share of NaN (unobserved) entries per feature, ``(obs_dim,)``."""
        if len(self) == 0:
            return np.zeros(self.obs_dim)
        return np.isnan(self.states).mean(axis=0)

    def summary(self) -> str:
        missing = self.missing_fraction
        text = (
            f"{self.source}: {len(self)} states x {self.obs_dim} features in {self.num_episodes} episode(s) "
            f"(lengths {int(self.episode_lengths.min())}..{int(self.episode_lengths.max())})"
        )
        partly = (missing > 0) & (missing < 1)
        if self.unobserved:
            text += f", {len(self.unobserved)} feature(s) unobserved {list(self.unobserved)}"
        if partly.any():
            text += f", {int(partly.sum())} feature(s) partly missing ({missing[partly].mean():.1%} of their entries)"
        return text

    # ---------------------------------------------------------------- transforms
    def thin(
        self, gap: int = 1, num_demos: int | None = None, drop_features: Iterable[int] | None = None
    ) -> Demonstrations:
        """Keep the first ``num_demos`` episodes, every ``gap``-th state, minus ``drop_features``.

        See the module docstring for how ``gap`` relates to the paper's ``G``.
        """
        if not is_int(gap, minimum=1):
            raise ValueError(f"gap must be an integer >= 1 (1 keeps every state), got {gap!r}")
        episodes = self.episodes()
        if num_demos is not None:
            if not is_int(num_demos, minimum=1):
                raise ValueError(f"num_demos must be an integer >= 1 or None, got {num_demos!r}")
            if num_demos > len(episodes):
                raise ValueError(f"num_demos={num_demos} but {self.source} holds only {len(episodes)} episode(s)")
            episodes = episodes[:num_demos]
        episodes = [ep[::gap] for ep in episodes]
        unobserved = self.unobserved
        if drop_features is not None:
            drop = _feature_indices(drop_features, self.obs_dim, self.source)
            keep = np.setdiff1d(np.arange(self.obs_dim), drop)
            if keep.size == 0:
                raise ValueError(
                    f"drop_features={list(drop_features)} would drop all {self.obs_dim} features of {self.source}"
                )
            episodes = [ep[:, keep] for ep in episodes]
            unobserved = tuple(
                int(np.searchsorted(keep, i)) for i in unobserved if i in keep
            )  # renumbered, dropped ones gone
        width = self.obs_dim if drop_features is None else int(keep.size)
        lengths = np.array([len(ep) for ep in episodes], dtype=np.int64)
        states = np.concatenate(episodes) if episodes else np.zeros((0, width), np.float32)
        spacing = None if self.frame_spacing is None else self.frame_spacing * int(gap)
        return Demonstrations(states, lengths, source=self.source, unobserved=unobserved, frame_spacing=spacing)

    def hide(self, features: Iterable[int] = (), fraction: float = 0.0, seed: int = 0) -> Demonstrations:
        """The same demonstrations as if recorded without some sensors: NaN where a feature was not observed.

        Args:
            features: Feature indices never observed (e.g. the velocities): NaN in every state,
                recorded in :attr:`unobserved` (a similarity model leaves them out of every loss).
            fraction: In ``[0, 1)``: each other feature is also missing in this share of the states
                (``round(fraction * num_states)`` states per feature, drawn independently per feature).
            seed: Seed of the states ``fraction`` blanks.

        Returns:
            A new :class:`Demonstrations` (this one is unchanged); itself when nothing is hidden.
        """
        hidden = _feature_indices(features, self.obs_dim, self.source, what="unobserved_features")
        if not is_number(fraction) or not 0.0 <= float(fraction) < 1.0:
            raise ValueError(
                f"unobserved_fraction must be a number in [0, 1) (the share of states each feature is missing "
                f"from), got {fraction!r}"
            )
        if not is_int(seed):
            raise ValueError(f"seed must be an integer, got {seed!r}")
        if hidden.size == self.obs_dim:
            raise ValueError(
                f"unobserved_features={hidden.tolist()} would leave none of the {self.obs_dim} features of "
                f"{self.source} observed"
            )
        if hidden.size == 0 and fraction == 0:
            return self
        states = self.states.copy()
        states[:, hidden] = np.nan
        count = int(round(float(fraction) * len(states)))
        if count:
            rng = np.random.default_rng(int(seed))
            for feature in np.setdiff1d(np.arange(self.obs_dim), hidden):
                states[rng.choice(len(states), size=count, replace=False), feature] = np.nan
        return Demonstrations(
            states,
            self.episode_lengths,
            source=self.source,
            unobserved=tuple(self.unobserved) + tuple(hidden.tolist()),
            frame_spacing=self.frame_spacing,
        )

    # ---------------------------------------------------------------- output
    def save(self, path: PathLike) -> None:
        """Write to ``.npz``, ``.csv`` or ``.parquet`` (by extension), readable by :func:`load_demos`."""
        path = os.fspath(path)
        ext = extension(path)
        parent = os.path.dirname(path)
        if parent:
            os.makedirs(parent, exist_ok=True)
        if ext == ".npz":
            np.savez_compressed(path, **{f"episode_{i}": ep for i, ep in enumerate(self.episodes())})
            return
        frame = self.to_frame()
        if ext == ".csv":
            frame.to_csv(path, index=False)
        else:
            frame.to_parquet(path, index=False)

    def to_frame(self):
        """A pandas DataFrame with columns ``episode``, ``step``, ``obs_0`` ... (row index in episode as step)."""
        import pandas as pd

        episode = np.repeat(np.arange(self.num_episodes), self.episode_lengths)
        step = np.arange(len(self)) - np.repeat(self._starts, self.episode_lengths)
        frame = pd.DataFrame(self.states, columns=[f"obs_{j}" for j in range(self.obs_dim)])
        frame.insert(0, "step", step)
        frame.insert(0, "episode", episode)
        return frame


# ==================================================================== loading
@dataclass(frozen=True)
class DemoSource:
    """Where a demonstration spec points, checked without reading the data.

    ``kind`` is ``"file"`` (``location`` a path), ``"shipped"`` (``location`` the package's
    file for that env and tier) or ``"minari"`` (``location`` a local dataset id).
    """

    spec: str
    kind: str
    location: str


def resolve_demos(spec: PathLike) -> DemoSource:
    """The one parser of demonstration specs: a file path, ``"shipped:<env id>[@<tier>]"`` or ``"minari:<id>"``.

    Cheap (no data is read), so configs call it while validating.

    Raises:
        FileNotFoundError: the file does not exist.
        DemoFormatError: unknown file extension, a directory, or no shipped demonstrations of that env/tier
            (the message lists what is shipped).
    """
    if isinstance(spec, str) and spec.startswith(MINARI_PREFIX):
        return DemoSource(spec, "minari", spec[len(MINARI_PREFIX) :])
    if isinstance(spec, str) and spec.startswith(SHIPPED_PREFIX):
        from rllib_moeguide.demos.shipped import shipped_demo_path

        try:
            return DemoSource(spec, "shipped", shipped_demo_path(spec[len(SHIPPED_PREFIX) :]))
        except ValueError as err:
            raise DemoFormatError(f"{spec}: {err}") from None
    path = os.fspath(spec)
    extension(path)
    if os.path.isdir(path):
        raise DemoFormatError(f"demonstration file {path!r} is a directory, not a file")
    if not os.path.isfile(path):
        raise FileNotFoundError(f"demonstration file {path!r} does not exist")
    return DemoSource(str(spec), "file", path)


def read_provenance(spec: PathLike) -> dict | None:
    """The provenance written beside a demonstration file (``<file>.json``: how, when and by which command it was made).

    ``python -m rllib_moeguide.demos generate`` writes it (env, source, seed, returns,
    command, date); None for Minari datasets, or a file without one (or an unreadable one).
    """
    source = resolve_demos(spec)
    if source.kind == "minari":
        return None
    try:
        with open(source.location + ".json") as handle:
            record = json.load(handle)
    except (OSError, ValueError):
        return None
    return record if isinstance(record, dict) else None


def load_demos(
    path: PathLike | Demonstrations,
    *,
    gap: int = 1,
    num_demos: int | None = None,
    drop_features: Iterable[int] | None = None,
) -> Demonstrations:
    """Load demonstrations, check them, and thin them.

    Args:
        path: A ``.npz``, ``.csv`` or ``.parquet`` file (see module docstring), a local
            Minari dataset as ``"minari:<dataset_id>"`` (needs the ``minari`` extra; never
            downloads), the package's own demonstrations as ``"shipped:<env id>"``
            (e.g. ``"shipped:Hopper-v5"``, its best tier) or ``"shipped:<env id>@<tier>"``
            (e.g. ``"shipped:Hopper-v5@open-loop"``; see :mod:`rllib_moeguide.demos.shipped`), or a
            :class:`Demonstrations` to thin.
        gap: Keep every ``gap``-th state of each episode (1: all). The paper's main
            experiments use 5 (G = 4 skipped states).
        num_demos: Keep the first ``num_demos`` episodes (``None``: all). Paper: ``l``.
        drop_features: Feature indices to remove (e.g. a position the agent does not
            observe); negative indices count from the end.

    Returns:
        The thinned :class:`Demonstrations` (at least one state).

    Raises:
        FileNotFoundError: the file does not exist.
        DemoFormatError: unknown extension, empty/corrupt/truncated file, non-numeric
            values, inconsistent widths, inf values, a feature that is NaN in every state.
        ValueError: bad ``gap`` / ``num_demos`` / ``drop_features``.
    """
    if isinstance(path, Demonstrations):
        demos = path
    else:
        source = resolve_demos(path)
        demos = (
            Demonstrations(*read_minari(source.location), source=source.spec)
            if source.kind == "minari"
            else _read(source.location)
        )
    demos = demos.thin(gap=gap, num_demos=num_demos, drop_features=drop_features)
    if len(demos) == 0:
        raise DemoFormatError(f"{demos.source}: no states left after gap={gap}, num_demos={num_demos}")
    all_nan = np.setdiff1d(np.flatnonzero(np.isnan(demos.states).all(axis=0)), demos.unobserved)
    if all_nan.size:
        raise DemoFormatError(
            f"{demos.source}: feature(s) {all_nan.tolist()} are NaN (unobserved) in every state"
            " (after thinning); drop them with drop_features=..."
        )
    return demos


def _read(path: str) -> Demonstrations:
    """Read a file that :func:`resolve_demos` found."""
    states, lengths, spacing = read_file(path)
    return Demonstrations(states, lengths, source=path, frame_spacing=spacing)


def _feature_indices(features: Iterable[int], obs_dim: int, source: str, what: str = "drop_features") -> np.ndarray:
    if isinstance(features, str) or not all(is_int(i) for i in _as_list(features)):
        raise ValueError(f"{what} must be a list of feature indices, got {features!r}")
    indices = [int(i) for i in features]
    for i in indices:
        if not -obs_dim <= i < obs_dim:
            raise ValueError(f"{what}: index {i} out of range for {obs_dim} features of {source}")
    normalised = sorted({i % obs_dim for i in indices})
    if len(normalised) != len(indices):
        raise ValueError(f"{what}={indices} names a feature twice")
    return np.array(normalised, dtype=np.int64)


def _as_list(values) -> list:
    try:
        return list(values)
    except TypeError:
        return [values]


def gap_from_paper_name(name: str) -> tuple[int, int]:
    """``(num_demos, gap)`` for the paper's setting names ``l10_g4`` (G skipped) or ``l10_s5`` (every s-th).

    >>> gap_from_paper_name("l10_g4"), gap_from_paper_name("l10_s5"), gap_from_paper_name("l1_g19")
    ((10, 5), (10, 5), (1, 20))
    """
    match = re.fullmatch(r"l(\d+)_([gs])(\d+)", name)
    if match is None:
        raise ValueError(
            f"setting name {name!r} must look like 'l10_g4' (G skipped states) or 'l10_s5' (every 5th state)"
        )
    num_demos, kind, value = int(match[1]), match[2], int(match[3])
    gap = value + 1 if kind == "g" else value
    if num_demos < 1 or gap < 1:
        raise ValueError(f"setting name {name!r}: l and the gap must be >= 1")
    return num_demos, gap
