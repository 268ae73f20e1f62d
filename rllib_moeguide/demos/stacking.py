"""Frame-stacked states: a state together with its change over ``k`` env steps.

The paper's appendix ("Illustrative example of possible pitfalls") names the remedy for a band that cannot see motion:
*"If the observation includes velocity or frame-stacked states, the agent is still incentivised to move"*. Without
velocity features a similarity model scores a posture, and a demonstrated posture held still or run backwards is paid
as much as the gait (bench/ablations: HalfCheetah and Swimmer, velocities unobserved). A frame-stacked state

    x_t = (s_t, s_t - s_{t-k})                                   width 2 d

carries the motion: held still, the change is 0; run backwards, it is negated; neither lies on the demonstrations'
manifold. ``k`` (``frame_offset``) is counted in **env steps** and is independent of the demonstrations' ``gap``: each
kept demonstration state is paired with the frame ``k`` env steps before it in its episode (the gap thins the pairs,
not the frames they are made of), and the agent's state with its own state ``k`` steps back in its episode. Before
step ``k`` the episode's first state stands in (a reset state's pair is the state with itself: change 0).

A file that stores only every ``g``-th env step (:attr:`Demonstrations.frame_spacing`, read from a CSV/Parquet file's
``step`` column) can pair only frames ``g``, ``2 g``, ... apart: :func:`check_frame_offset` says which. Unobserved
features stay unobserved in the change too (NaN - x = NaN), so they stay out of every loss.

Pure numpy: the replay buffers (:class:`EpisodeLookback`), the fit, the calibration and the tools share it.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from rllib_moeguide.checks import is_int
from rllib_moeguide.demos.io import Demonstrations

__all__ = [
    "stack_frames",
    "stack_demos",
    "stacked_names",
    "lookback_indices",
    "check_frame_offset",
    "allowed_offsets",
    "EpisodeLookback",
    "DELTA_PREFIX",
]

#: Name prefix of a change feature: ``"d(bthigh)"`` is ``bthigh_t - bthigh_{t-k}``.
DELTA_PREFIX = "d"


def stack_frames(states: np.ndarray, previous: np.ndarray) -> np.ndarray:
    """``(n, d), (n, d) -> (n, 2 d)`` float32: ``concat(states, states - previous)``."""
    states = np.asarray(states, dtype=np.float32)
    previous = np.asarray(previous, dtype=np.float32)
    if states.shape != previous.shape or states.ndim != 2:
        raise ValueError(
            f"stack_frames: states {states.shape} and previous {previous.shape} must both be (n, d) of one shape"
        )
    return np.concatenate([states, states - previous], axis=1)


def stacked_names(names: Sequence[str]) -> list[str]:
    """Feature names of stacked states: the state's, then ``d(name)`` for each change."""
    return [*names, *(f"{DELTA_PREFIX}({name})" for name in names)]


def lookback_indices(episode_lengths: np.ndarray, rows: int) -> np.ndarray:
    """For every state of consecutive episodes, the index of the state ``rows`` rows earlier in its episode (its
    episode's first state while fewer precede it), ``(sum(episode_lengths),)`` int64."""
    lengths = np.asarray(episode_lengths, dtype=np.int64)
    starts = np.repeat(np.concatenate([[0], np.cumsum(lengths)[:-1]]), lengths)
    index = np.arange(int(lengths.sum()), dtype=np.int64)
    return np.maximum(index - int(rows), starts)


def allowed_offsets(spacing: int, count: int = 3) -> list[int]:
    """The first ``count`` frame offsets a file storing every ``spacing``-th env step allows."""
    return [spacing * i for i in range(1, count + 1)]


def check_frame_offset(demos: Demonstrations, offset: int, *, key: str = "frame_offset") -> int:
    """The offset ``offset`` (env steps) as rows of ``demos``; ``ValueError`` naming ``key`` when it cannot be paired.

    Refused: an offset below 1; one that is not a multiple of the file's :attr:`~Demonstrations.frame_spacing`
    (saying which offsets it allows); one the file's irregular step numbers cannot pair; one as long as the longest
    episode (no state would have a frame that far back); demonstrations whose episodes are all a single state.
    """
    if not is_int(offset, minimum=1):
        raise ValueError(f"{key} ({offset!r}) must be an integer >= 1: the env steps between a state and its pair")
    spacing = demos.frame_spacing
    if spacing is None:
        raise ValueError(
            f"{key}: the step numbers of {demos.source} are not evenly spaced within its episodes, so no state can be "
            "paired with the frame a fixed number of env steps before it; frame stacking needs evenly spaced steps"
        )
    if offset % spacing:
        raise ValueError(
            f"{key} ({offset}): {demos.source} holds every {spacing}-th env step only, so it can pair frames "
            f"{', '.join(map(str, allowed_offsets(spacing)))}, ... env steps apart (a multiple of {spacing})"
        )
    rows = offset // spacing
    longest = int(demos.episode_lengths.max()) if demos.num_episodes else 0
    if longest < 2:
        raise ValueError(
            f"{key}: every episode of {demos.source} holds a single state: no state has an earlier frame to pair with"
        )
    if rows >= longest:
        raise ValueError(
            f"{key} ({offset}) is longer than every demonstration episode of {demos.source} (the longest spans "
            f"{(longest - 1) * spacing} env steps): allowed 1..{(longest - 1) * spacing}"
            + (f" in multiples of {spacing}" if spacing > 1 else "")
        )
    return rows


def stack_demos(demos: Demonstrations, offset: int, *, check: bool = True) -> Demonstrations:
    """``demos`` at full rate as frame-stacked states ``(s_t, s_t - s_{t-offset})``, same episodes, width ``2 d``.

    Thin the result with the gap afterwards (``load_demos(stacked, gap=...)``): the gap keeps pairs, the pairs are
    made of the frames the file holds. A feature unobserved in ``demos`` is unobserved in its change too.
    ``check=False`` (an agent's or a random policy's rollouts, whose episodes may all be shorter than the offset)
    pairs every state as the agent's are paired -- with the episode's first state while fewer precede it -- instead
    of refusing offsets :func:`check_frame_offset` refuses for demonstrations.
    """
    if check:
        rows = check_frame_offset(demos, offset)
    else:
        spacing = demos.frame_spacing or 1
        if not is_int(offset, minimum=1) or offset % spacing:
            raise ValueError(f"frame_offset ({offset!r}) must be an integer >= 1 and a multiple of {spacing}")
        rows = offset // spacing
    previous = demos.states[lookback_indices(demos.episode_lengths, rows)]
    stacked = stack_frames(demos.states, previous)
    d = demos.obs_dim
    return Demonstrations(
        stacked,
        demos.episode_lengths,
        source=f"{demos.source} (frame-stacked, offset {offset})",
        unobserved=tuple(demos.unobserved) + tuple(d + i for i in demos.unobserved),
        frame_spacing=demos.frame_spacing,
    )


class EpisodeLookback:
    """The agent's side: each incoming transition's state ``s_{t+1}`` paired with ``s_{t+1-offset}`` of its episode.

    Episodes arrive in chunks (RLlib ``SingleAgentEpisode`` pieces of one episode, in order); the last ``offset``
    states of every open episode are kept between chunks (by episode id), so a chunk's early states find their pair in
    the previous chunk, and dropped when the episode ends. The first chunk of an episode pairs its first ``offset``
    states with the reset state. A continuing chunk whose earlier chunks were not seen (a buffer restored
    into a process whose EnvRunners kept their episodes) falls back to the chunk's own first state, and is counted in
    :attr:`num_unseen_starts`.

    Args:
        offset: ``k``, in env steps (the agent's states are every env step).
    """

    def __init__(self, offset: int) -> None:
        if not is_int(offset, minimum=1):
            raise ValueError(f"frame_offset ({offset!r}) must be an integer >= 1")
        self.offset = int(offset)
        self._tails: dict[str, np.ndarray] = {}
        #: Continuing chunks that arrived without their episode's earlier states (see the class docstring).
        self.num_unseen_starts = 0

    def __len__(self) -> int:
        return len(self._tails)

    def previous(self, episode_id: str, t_started: int, observations: np.ndarray, done: bool) -> np.ndarray:
        """The pair of each next state of one chunk.

        Args:
            episode_id: The episode's id (``SingleAgentEpisode.id_``).
            t_started: The chunk's first timestep in its episode (0: the episode starts here).
            observations: ``(n + 1, d)``: the chunk's states ``s_{t0} .. s_{t0+n}`` (its transitions' next states are
                rows ``1 .. n``).
            done: Whether the episode ends with this chunk (its tail is then dropped).

        Returns:
            ``(n, d)`` float32: for row ``j`` (state ``s_{t0+j}``, ``j = 1..n``), ``s_{max(t0+j-offset, 0)}``.
        """
        obs = np.asarray(observations, dtype=np.float32).reshape(len(observations), -1)
        tail = self._tails.pop(episode_id, None)  # ids are unique: a known id continues its episode
        if tail is None:
            if t_started != 0:
                self.num_unseen_starts += 1
            tail = np.repeat(obs[:1], self.offset - 1, axis=0)  # the reset (or first seen) state stands in
        # history[i] = s_{t0 - (offset - 1) + i}; the pair of s_{t0+j} is history[j - 1].
        history = np.concatenate([tail[len(tail) - (self.offset - 1) :], obs])
        n = len(obs) - 1
        pairs = history[:n]
        if not done:  # the next chunk starts at s_{t0+n}: it needs the offset - 1 states before that one
            self._tails[episode_id] = history[len(history) - self.offset : len(history) - 1]
        return pairs

    def get_state(self) -> dict:
        return {"offset": self.offset, "tails": {key: value.copy() for key, value in self._tails.items()}}

    def set_state(self, state: dict) -> None:
        self._tails = {key: np.asarray(value, dtype=np.float32) for key, value in state.get("tails", {}).items()}
