"""The fast replay path's buffer: transitions in flat numpy ring buffers, batches by index.

RLlib's episode buffers keep ``SingleAgentEpisode`` objects and build one small episode
per sampled transition, which the learner connector then turns back into a batch --
every update, ~256 episodes. Here the episodes coming from the EnvRunners are converted
**once, at** :meth:`FlatReplayBuffer.add`, into preallocated arrays::

    obs[i], actions[i], rewards[i], next_obs[i], terminateds[i], r_sim[i]

and :meth:`FlatReplayBuffer.sample` gathers a batch with one fancy-index per column, ready
for ``Learner.update(batch=...)``. The MoE-GUIDE semantics are those of every guided
buffer (:class:`~rllib_moeguide.rllib.replay.guidance.GuidanceMixin`): R_sim computed once
per transition on ``s_{t+1}`` as it enters, ``beta_t`` applied at sample time with ``t`` =
env steps added. No RLlib import: it reads the episode chunks it is given by duck typing.

Episode ends: a transition is ``terminated`` only on the last step of an episode that
terminated; a truncated episode's last transition keeps ``terminated = False`` and its
real final observation as ``next_obs``, so the critic bootstraps through time limits.

Prioritized sampling follows RLlib's ``PrioritizedEpisodeReplayBuffer`` (Schaul et al.,
2016): new transitions get the largest priority seen so far, a transition is drawn with
probability ``p_i**alpha / sum_j p_j**alpha``, the importance weight is
``(N * P(i))**-priority_beta / max_j (N * P(j))**-priority_beta`` (``N`` = stored
transitions; RLlib's ``replay_buffer_config["beta"]``, not the guidance weight beta_t), and
after an update the priority becomes ``max(|td_error|, 1e-12)``. The sum-tree is vectorised
(:mod:`.sum_tree`).
"""

from __future__ import annotations

from typing import Any

import numpy as np

from rllib_moeguide.checks import is_int
from rllib_moeguide.rllib.replay.guidance import GuidanceMixin
from rllib_moeguide.rllib.replay.sum_tree import SumTree

__all__ = ["FlatReplayBuffer", "OBS", "NEXT_OBS", "ACTIONS", "REWARDS", "TERMINATEDS", "WEIGHTS", "N_STEP"]

# Batch keys, as RLlib's SAC learner reads them (ray.rllib.core.columns.Columns values).
OBS, NEXT_OBS, ACTIONS, REWARDS, TERMINATEDS = "obs", "new_obs", "actions", "rewards", "terminateds"
WEIGHTS, N_STEP = "weights", "n_step"
_STORED = ("obs", "next_obs", "actions", "rewards", "terminateds", "r_sim")


class FlatReplayBuffer(GuidanceMixin):
    """Ring buffer of single-step transitions with MoE-GUIDE's reward composition.

    Args:
        capacity: Transitions kept; the oldest are overwritten.
        prioritized: Prioritized (RLlib's ``alpha``/``beta`` semantics) or uniform sampling.
        alpha: Prioritization exponent (0 = uniform, 1 = fully proportional).
        priority_beta: Importance-sampling exponent (0 = no correction, 1 = full);
            RLlib's ``replay_buffer_config["beta"]``. Not the guidance weight beta_t
            (:meth:`current_beta`).
        seed: Seed of the sampling generator.

    Call :meth:`configure_guidance` (from the mixin) before adding.
    """

    def __init__(
        self,
        capacity: int,
        *,
        prioritized: bool = False,
        alpha: float = 0.6,
        priority_beta: float = 0.4,
        seed: int | None = None,
    ) -> None:
        if not is_int(capacity, minimum=1):
            raise ValueError(f"FlatReplayBuffer: capacity must be an integer >= 1, got {capacity!r}")
        if not alpha >= 0:
            raise ValueError(f"FlatReplayBuffer: alpha must be >= 0, got {alpha!r}")
        if not priority_beta >= 0:
            raise ValueError(
                f"FlatReplayBuffer: priority_beta (replay_buffer_config['beta']) must be >= 0, got {priority_beta!r}"
            )
        self.capacity = int(capacity)
        self.prioritized = bool(prioritized)
        self.alpha, self.priority_beta = float(alpha), float(priority_beta)
        self.rng = np.random.default_rng(seed)
        self._data: dict[str, np.ndarray] | None = None
        self._size = 0
        self._pos = 0
        self._tree = SumTree(self.capacity) if self.prioritized else None
        self._max_priority = 1.0
        #: Slots of the last sampled batch (what update_priorities sets by default).
        self.last_sampled: np.ndarray | None = None
        #: Transitions ever added and drawn (lifetime counters).
        self.num_added = 0
        self.num_sampled = 0

    def __len__(self) -> int:
        return self._size

    # ------------------------------------------------------------------ adding
    def add(self, episodes) -> None:
        """Store every transition of ``episodes`` (RLlib ``SingleAgentEpisode`` chunks)."""
        episodes = [eps for eps in (episodes if isinstance(episodes, list) else [episodes]) if len(eps)]
        if not episodes:
            return
        obs, next_obs, actions, rewards, terminateds = [], [], [], [], []
        for eps in episodes:
            n = len(eps)
            o = np.asarray(eps.get_observations(slice(0, n + 1)), dtype=np.float32)
            obs.append(o[:-1])
            next_obs.append(o[1:])
            actions.append(np.asarray(eps.get_actions(slice(0, n))))
            rewards.append(np.asarray(eps.get_rewards(slice(0, n)), dtype=np.float32))
            done = np.zeros(n, dtype=bool)
            done[-1] = bool(eps.is_terminated)
            terminateds.append(done)
        columns = {
            "obs": np.concatenate(obs),
            "next_obs": np.concatenate(next_obs),
            "actions": np.concatenate(actions),
            "rewards": np.concatenate(rewards),
            "terminateds": np.concatenate(terminateds),
        }
        self._check_shapes(columns)  # before scoring: a refused batch leaves no trace
        intrinsic = None
        if self.similarity is not None:
            intrinsic = self._score_episodes(episodes, columns["next_obs"])
            columns["r_sim"] = np.concatenate(intrinsic).astype(np.float32)
        else:
            columns["r_sim"] = np.zeros(len(columns["rewards"]), dtype=np.float32)
            if self.online is not None:
                intrinsic = self._score_online(episodes, columns["obs"], columns["actions"], columns["next_obs"])
        self._track_episodes(episodes, intrinsic)
        self._write(columns)
        self.env_steps += len(columns["rewards"])

    def _check_shapes(self, columns: dict[str, np.ndarray]) -> None:
        if self._data is None:
            return
        for key, value in columns.items():
            if value.shape[1:] != self._data[key].shape[1:]:
                raise ValueError(
                    f"FlatReplayBuffer.add: {key} has shape {value.shape[1:]} per step, the buffer holds "
                    f"{self._data[key].shape[1:]}"
                )

    def _write(self, columns: dict[str, np.ndarray]) -> None:
        n = len(columns["rewards"])
        if self._data is None:
            self._data = {
                key: np.zeros((self.capacity, *value.shape[1:]), dtype=value.dtype) for key, value in columns.items()
            }
        if n > self.capacity:  # only the newest `capacity` survive
            columns = {key: value[-self.capacity :] for key, value in columns.items()}
            n = self.capacity
        slots = (self._pos + np.arange(n)) % self.capacity
        for key, value in columns.items():
            self._data[key][slots] = value
        if self._tree is not None:
            self._tree.set(slots, self._max_priority**self.alpha)
        self._pos = int((self._pos + n) % self.capacity)
        self._size = min(self.capacity, self._size + n)
        self.num_added += n

    # ------------------------------------------------------------------ sampling
    def sample(self, batch_size: int) -> dict[str, np.ndarray]:
        """A training batch of ``batch_size`` transitions (drawn with replacement), rewards composed.

        Keys: ``obs``, ``new_obs``, ``actions``, ``rewards`` (``r_env`` plus the method's
        bonus), ``terminateds``, ``weights`` (importance weights; ones if uniform) and
        ``n_step`` (ones).
        """
        if self._size == 0:
            raise ValueError("FlatReplayBuffer.sample: the buffer is empty")
        if self._tree is not None:
            idx = self._tree.sample(batch_size, self.rng)
            total = self._tree.total()
            p_min = self._tree.min() / total
            max_weight = (p_min * self._size) ** (-self.priority_beta)
            weights = ((self._tree[idx] / total * self._size) ** (-self.priority_beta) / max_weight).astype(np.float32)
        else:
            idx = self.rng.integers(0, self._size, size=batch_size)
            weights = np.ones(batch_size, dtype=np.float32)
        self.last_sampled = idx
        self.num_sampled += batch_size
        data = self._data
        batch = {
            OBS: data["obs"][idx],
            NEXT_OBS: data["next_obs"][idx],
            ACTIONS: data["actions"][idx],
            TERMINATEDS: data["terminateds"][idx],
            WEIGHTS: weights,
            N_STEP: np.ones(batch_size, dtype=np.int64),
        }
        batch[REWARDS] = self._compose(data["rewards"][idx], data["r_sim"][idx], batch)
        return batch

    def _compose(self, r_env: np.ndarray, r_sim: np.ndarray, batch: dict) -> np.ndarray:
        bonus = self._sampled_bonus(lambda: r_sim, lambda: (batch[OBS], batch[ACTIONS], batch[NEXT_OBS]))
        if bonus is None:
            return r_env
        intrinsic, beta = bonus
        if intrinsic.dtype == np.float32:  # stored R_sim: float32 arithmetic
            beta = np.float32(beta)
        return np.asarray(self.method_spec.compose(r_env, intrinsic, beta)).astype(np.float32)

    def update_priorities(self, td_errors: np.ndarray, indices: np.ndarray | None = None) -> None:
        """Set priorities ``max(|td|, 1e-12)`` of the last sampled batch (or of ``indices``)."""
        if self._tree is None:
            return
        indices = self.last_sampled if indices is None else np.asarray(indices)
        if indices is None:
            raise ValueError("FlatReplayBuffer.update_priorities: nothing sampled yet")
        priorities = np.maximum(np.abs(np.asarray(td_errors, dtype=np.float64)), 1e-12)
        if priorities.shape != indices.shape:
            raise ValueError(
                f"FlatReplayBuffer.update_priorities: {priorities.shape[0]} TD errors for {indices.shape[0]} "
                "sampled transitions"
            )
        self._tree.set(indices, priorities**self.alpha)
        self._max_priority = max(self._max_priority, float(priorities.max()))

    # ------------------------------------------------------------------ metrics and state
    def get_metrics(self) -> dict[str, Any]:
        return {
            "num_transitions_stored": self._size,
            "num_transitions_added_lifetime": self.num_added,
            "num_transitions_sampled_lifetime": self.num_sampled,
        }

    def get_state(self) -> dict[str, Any]:
        """The stored transitions (only if ``store_buffer_in_checkpoints``; the algorithm saves the schedule
        state anyway)."""
        state: dict[str, Any] = {
            "capacity": self.capacity,
            "size": self._size,
            "pos": self._pos,
            "max_priority": self._max_priority,
            "num_added": self.num_added,
            "num_sampled": self.num_sampled,
            "rng": self.rng.bit_generator.state,
            "data": None
            if self._data is None
            else {key: value[: self._size].copy() for key, value in self._data.items()},
        }
        if self._tree is not None:
            state["tree"] = self._tree.get_state()
        return state

    def set_state(self, state: dict[str, Any]) -> None:
        if int(state["capacity"]) != self.capacity:
            raise ValueError(
                f"FlatReplayBuffer.set_state: the checkpointed buffer has capacity {state['capacity']}, this "
                f"one {self.capacity} (replay_buffer_config['capacity'])"
            )
        self._size, self._pos = int(state["size"]), int(state["pos"])
        self._max_priority = float(state["max_priority"])
        self.num_added, self.num_sampled = int(state["num_added"]), int(state["num_sampled"])
        self.rng.bit_generator.state = state["rng"]
        if state["data"] is None:
            self._data = None
        else:
            self._data = {
                key: np.zeros((self.capacity, *value.shape[1:]), dtype=value.dtype)
                for key, value in state["data"].items()
            }
            for key, value in state["data"].items():
                self._data[key][: self._size] = value
        if self._tree is not None and "tree" in state:
            self._tree.set_state(state["tree"])
