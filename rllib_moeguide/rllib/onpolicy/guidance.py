"""Guidance for on-policy learners: every sampled transition scored once, on the driver, before any Learner sees it.

An on-policy algorithm trains on each transition in the iteration it was sampled in, so
R_sim is computed where the replay buffers compute it -- as the transition arrives, from the
EnvRunners, on the driver -- and the weight is applied at once, per transition:

    bonus_i = beta_{t_i} * R_sim(s_{i+1})      t_i = the global env-step index of transition i

with ``t_i`` counted in the order the sampled chunks arrive (RLlib's own
``num_env_steps_sampled_lifetime`` before the batch, plus the transition's position in it),
so one batch spans many betas, and an iteration boundary changes nothing. The bonus goes
into each episode chunk as the column :data:`BONUS` (``extra_model_outputs``, which RLlib
carries through episode slicing, sharding across Learners and its train-batch building);
the chunk's rewards stay the env's. On the Learner, :class:`~.connector.AddGuidanceBonus`
adds the column to the rewards just before GAE.

Why on the driver and not in the Learner connector: the default recipe's ``novelty="recent"``
decays R_sim by visits over each episode's recent steps, which needs every chunk of an
episode in arrival order (Learners get shards), and the episode records
(``moe_guide/episodes``: intrinsic return per episode) are made here too. The similarity
model therefore never travels to a Learner. Reward compositions (see
:mod:`rllib_moeguide.rllib.replay.guidance`): ``moe_guide`` r_env + bonus (beta decays),
``ir`` bonus only (beta0), ``er`` r_env (no column) -- each method's ``compose`` (:mod:`rllib_moeguide.methods`).
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from rllib_moeguide.methods import get_method, method_names
from rllib_moeguide.rllib.replay.guidance import GuidanceMixin

__all__ = ["EpisodeGuidance", "BONUS", "ON_POLICY_COMPOSITIONS"]

#: The episode column (``extra_model_outputs`` key, then a train-batch column) holding beta_t * R_sim per step.
BONUS = "moe_guide_bonus"
#: The reward compositions an on-policy learner can take: a method's intrinsic reward must be R_sim (RND/ICM train
#: online modules on replayed batches; rllib_moeguide.methods declares which methods PPO supports).
ON_POLICY_COMPOSITIONS = tuple(name for name in method_names("ppo") if not get_method(name).must_pretrain)


class EpisodeGuidance(GuidanceMixin):
    """The replay buffers' guidance (R_sim once per transition, novelty, records, metrics) for sampled episode
    chunks."""

    def __init__(self, **guidance) -> None:
        self.configure_guidance(**guidance)
        if "ppo" not in self.method_spec.algorithms:
            raise ValueError(f"on-policy guidance: method {self.method!r} is not supported, only {method_names('ppo')}")

    def score(self, episodes: Sequence, env_steps_before: int) -> int:
        """Score the chunks of one sample (in arrival order) and attach their bonus column; returns the
        transitions scored.

        Args:
            episodes: RLlib ``SingleAgentEpisode`` chunks, as the EnvRunners returned them.
            env_steps_before: Global env steps sampled before these chunks (the first one's ``t``).
        """
        episodes = [episode for episode in episodes if len(episode)]
        self.env_steps = int(env_steps_before)
        if not episodes:
            return 0
        lengths = [len(episode) for episode in episodes]
        total = sum(lengths)
        intrinsic = None
        if self.similarity is not None:
            next_obs = np.concatenate(
                [
                    np.asarray(e.get_observations(slice(1, n + 1)), dtype=np.float32).reshape(n, -1)
                    for e, n in zip(episodes, lengths)
                ]
            )
            intrinsic = self._score_episodes(episodes, next_obs)  # R_sim once per transition (+ novelty), counted
        if self.method_spec.pays_intrinsic and intrinsic is not None:
            r_sim = np.concatenate(intrinsic).astype(np.float64)
            beta = np.broadcast_to(
                np.asarray(self.method_spec.beta(self.schedule, self.env_steps + np.arange(total)), dtype=np.float64),
                total,
            )
            bonus = (beta * r_sim).astype(np.float32)  # beta_t * R_sim; the learner connector composes it with r_env
            self._iter["sampled"] += total
            self._iter["sampled_r_int_sum"] += float(r_sim.sum())
            self._iter["sampled_bonus_sum"] += float(bonus.sum())
            for episode, values in zip(episodes, np.split(bonus, np.cumsum(lengths)[:-1])):
                attach_column(episode, BONUS, values)
        self._track_episodes(episodes, intrinsic)
        self.env_steps += total
        return total


def attach_column(episode, key: str, values: np.ndarray) -> None:
    """Put ``values`` (one per step of the chunk) into ``episode.extra_model_outputs[key]``, lookback zero-filled.

    The chunk's other per-step columns (actions, rewards, model outputs) carry a lookback
    of earlier steps; the new column gets the same lookback, filled with zeros, so RLlib's
    slicing and indexing treat it like the others.
    """
    from ray.rllib.env.utils.infinite_lookback_buffer import InfiniteLookbackBuffer

    if len(values) != len(episode):
        raise ValueError(f"attach_column({key!r}): {len(values)} values for an episode chunk of {len(episode)} steps")
    lookback = episode.actions.lookback
    data = np.concatenate([np.zeros(lookback, dtype=values.dtype), values])
    episode.extra_model_outputs[key] = InfiniteLookbackBuffer(
        data=data if episode.is_numpy else list(data), lookback=lookback
    )
