"""RLlib's episode replay buffers with MoE-GUIDE's reward composition (``fast_path(replay="episode")``).

R_sim (see :mod:`.guidance`) is stored as the per-timestep episode column ``r_sim``
(``extra_model_outputs``), so it travels with the episode through concatenation, eviction
and buffer checkpoints; sampled transitions get ``r_env + beta_t R_sim`` written into
their reward. SAC's and DQN's own training loop (RLlib's) uses these buffers.
"""

from __future__ import annotations

import numpy as np
from ray.rllib.env.utils.infinite_lookback_buffer import InfiniteLookbackBuffer
from ray.rllib.utils.replay_buffers.episode_replay_buffer import EpisodeReplayBuffer
from ray.rllib.utils.replay_buffers.prioritized_episode_buffer import PrioritizedEpisodeReplayBuffer

from rllib_moeguide.rllib.replay.guidance import GuidanceMixin

__all__ = [
    "R_SIM",
    "EpisodeGuidanceMixin",
    "MoEGuideEpisodeReplayBuffer",
    "MoEGuidePrioritizedEpisodeReplayBuffer",
    "guided_buffer_class",
]

#: Episode column (``extra_model_outputs`` key) holding R_sim of each transition.
R_SIM = "r_sim"
# Columns the episode buffers themselves add to sampled episodes.
_BUFFER_COLUMNS = ("weights", "n_step")


class EpisodeGuidanceMixin(GuidanceMixin):
    """Guidance on RLlib episode buffers: R_sim as an episode column, rewards shaped in the sampled episodes."""

    # ------------------------------------------------------------------ adding
    def add(self, episodes) -> None:
        episodes = episodes if isinstance(episodes, list) else [episodes]
        live = [eps for eps in episodes if len(eps)]
        if live:
            intrinsic = None
            if self.similarity is not None:
                intrinsic = self._attach_r_sim(live)
            elif self.online is not None:
                obs = np.concatenate(
                    [np.asarray(eps.get_observations(slice(0, len(eps))), dtype=np.float32) for eps in live]
                )
                next_obs = np.concatenate(
                    [np.asarray(eps.get_observations(slice(1, len(eps) + 1)), dtype=np.float32) for eps in live]
                )
                actions = np.concatenate([np.asarray(eps.get_actions(slice(0, len(eps)))) for eps in live])
                intrinsic = self._score_online(live, obs, actions, next_obs)
            self._track_episodes(live, intrinsic)
        self.env_steps += sum(len(eps) for eps in live)
        super().add(episodes)

    def _attach_r_sim(self, episodes: list) -> list[np.ndarray]:
        next_obs = [np.asarray(eps.get_observations(slice(1, len(eps) + 1)), dtype=np.float32) for eps in episodes]
        per_episode = self._score_episodes(episodes, np.concatenate(next_obs))
        for eps, values in zip(episodes, per_episode):
            # Same lookback as the episode's other per-step columns, so that chunks
            # concatenate (concat_episode extends every extra_model_outputs key).
            lookback = next(iter(eps.extra_model_outputs.values())).lookback if eps.extra_model_outputs else 0
            data = np.concatenate([np.zeros(lookback, np.float32), values])
            eps.extra_model_outputs[R_SIM] = InfiniteLookbackBuffer(
                data=data if eps.is_numpy else list(data), lookback=lookback
            )
        return per_episode

    # ------------------------------------------------------------------ sampling
    def sample(self, *args, **kwargs):
        # The prioritized buffer records which stored transitions it drew, so R_sim is read
        # straight from the stored episodes; the uniform one does not, so R_sim has to come
        # along as an extra column of every sampled episode (slower, same result).
        direct = isinstance(self, PrioritizedEpisodeReplayBuffer)
        wants_extras = bool(kwargs.get("include_extra_model_outputs", False))
        if self.similarity is not None and not direct:
            kwargs["include_extra_model_outputs"] = True
        sampled = super().sample(*args, **kwargs)
        if not sampled:
            return sampled

        def r_sim():
            if direct:
                return self._stored_r_sim()
            return np.array([eps.get_extra_model_outputs(R_SIM, 0) for eps in sampled], dtype=np.float64)

        def transitions():
            obs = np.stack([eps.get_observations(0) for eps in sampled])
            next_obs = np.stack([eps.get_observations(-1) for eps in sampled])
            return obs, np.stack([eps.get_actions(0) for eps in sampled]), next_obs

        bonus = self._sampled_bonus(r_sim, transitions)
        if bonus is not None:
            intrinsic, beta = bonus
            self._shape_rewards(sampled, intrinsic, beta)
        if not wants_extras and kwargs.get("include_extra_model_outputs"):
            for eps in sampled:
                for key in [k for k in eps.extra_model_outputs if k not in _BUFFER_COLUMNS]:
                    del eps.extra_model_outputs[key]
        return sampled

    def _stored_r_sim(self) -> np.ndarray:
        """R_sim of the transitions the prioritized buffer just drew, in sample order."""
        values = np.empty(len(self._last_sampled_indices), dtype=np.float64)
        for i, tree_idx in enumerate(self._last_sampled_indices):
            episode_idx, ts = self._indices[self._tree_idx_to_sample_idx[tree_idx]][:2]
            column = self.episodes[episode_idx - self._num_episodes_evicted].extra_model_outputs[R_SIM]
            values[i] = column.data[column.lookback + ts]
        return values

    def _shape_rewards(self, sampled: list, intrinsic: np.ndarray, beta: float) -> None:
        # Each sampled episode is one transition with one reward. Written into its reward
        # buffer directly: set_rewards() validates indices per call, ~4 us x 256 per update.
        compose = self.method_spec.compose
        for eps, r_int in zip(sampled, intrinsic):
            rewards = eps.rewards
            i = rewards.lookback
            rewards.data[i] = compose(float(rewards.data[i]), float(r_int), beta)


class MoEGuideEpisodeReplayBuffer(EpisodeGuidanceMixin, EpisodeReplayBuffer):
    """RLlib's uniform :class:`EpisodeReplayBuffer` with MoE-GUIDE's intrinsic reward."""


class MoEGuidePrioritizedEpisodeReplayBuffer(EpisodeGuidanceMixin, PrioritizedEpisodeReplayBuffer):
    """RLlib's :class:`PrioritizedEpisodeReplayBuffer` (SAC's default) with MoE-GUIDE's intrinsic reward."""


_BY_RLLIB_TYPE = {
    "EpisodeReplayBuffer": MoEGuideEpisodeReplayBuffer,
    "PrioritizedEpisodeReplayBuffer": MoEGuidePrioritizedEpisodeReplayBuffer,
}


def guided_buffer_class(rllib_type: str) -> type:
    """Our subclass for RLlib's buffer type string (the only form ``SACConfig.validate`` accepts)."""
    try:
        return _BY_RLLIB_TYPE[rllib_type]
    except KeyError:
        raise ValueError(
            f"replay_buffer_config['type'] = {rllib_type!r} is not supported by MoE-GUIDE; "
            f"allowed: {sorted(_BY_RLLIB_TYPE)} (single-agent episode buffers)"
        ) from None
