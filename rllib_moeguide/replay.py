"""Replay buffers that add MoE-GUIDE's intrinsic reward to SAC's training batches.

R_sim is computed **once per transition, when the transition enters the buffer**
(batched over all incoming episode chunks), and stored with it as the per-timestep
episode column ``r_sim`` (``extra_model_outputs``), so it travels with the episode
through concatenation, eviction and buffer checkpoints. It is never recomputed.

Which state: R_sim of transition ``(s_t, a_t, r_t, s_{t+1})`` is taken on ``s_{t+1}``,
the state the action led to. A reward on ``s_t`` would be the same for every action
taken in ``s_t`` and reach the critic only through bootstrapping one step later; on
``s_{t+1}`` it credits the action that reached the expert-like state directly (the
usual convention for state-based exploration bonuses such as RND). The first state of
an episode is never rewarded, which is harmless: no action led there.

The weight ``beta_t`` is applied at **sample time**, with ``t`` = the global number of
env steps at that moment, so old transitions follow the schedule too::

    method "moe_guide":  r = r_env + beta0 * decay**t * R_sim(s_{t+1})
    method "ir":         r = beta0 * R_sim(s_{t+1})       (intrinsic only, no decay)
    method "er":         r = r_env                          (R_sim only logged, if a model is set)
    methods "er_rnd" / "er_icm": r = r_env + beta0 * decay**t * r_int, with r_int from an
        online RND / ICM module, computed on the sampled batch (it changes as the module
        trains on those batches) -- not stored.

Only ``n_step = 1`` is supported (the paper's setting): with n-step returns the buffer
discounts rewards internally, and a stored per-step column is not discounted with
them; ``MoEGuideConfig.validate()`` rejects ``n_step > 1``.
"""

from __future__ import annotations

from typing import Any, Optional

import numpy as np

from ray.rllib.env.utils.infinite_lookback_buffer import InfiniteLookbackBuffer
from ray.rllib.utils.replay_buffers.episode_replay_buffer import EpisodeReplayBuffer
from ray.rllib.utils.replay_buffers.prioritized_episode_buffer import PrioritizedEpisodeReplayBuffer

from rllib_moeguide.intrinsic import OnlineIntrinsicReward, SimilarityReward
from rllib_moeguide.rewards import BetaSchedule

__all__ = [
    "R_SIM",
    "METHODS",
    "GuidanceMixin",
    "MoEGuideEpisodeReplayBuffer",
    "MoEGuidePrioritizedEpisodeReplayBuffer",
    "guided_buffer_class",
]

#: Episode column (``extra_model_outputs`` key) holding R_sim of each transition.
R_SIM = "r_sim"
#: The reward compositions a buffer can apply (see module docstring).
METHODS = ("er", "moe_guide", "ir", "er_rnd", "er_icm")
# Columns the episode buffers themselves add to sampled episodes.
_BUFFER_COLUMNS = ("weights", "n_step")


class GuidanceMixin:
    """The intrinsic-reward logic shared by the uniform and prioritized buffers.

    Call :meth:`configure_guidance` once after construction. State that must survive a
    restore (env-step counter, lifetime counts) is read and written through
    :meth:`get_guidance_state` / :meth:`set_guidance_state` by the algorithm; it is not
    part of the buffer's own (optional) checkpoint state.
    """

    def configure_guidance(
        self,
        *,
        method: str,
        schedule: BetaSchedule,
        similarity: Optional[SimilarityReward] = None,
        online: Optional[OnlineIntrinsicReward] = None,
    ) -> None:
        """Set what the buffer adds to rewards. ``online`` (RND/ICM) may be attached later, as ``buffer.online``."""
        if method not in METHODS:
            raise ValueError(f"method must be one of {list(METHODS)}, got {method!r}")
        if method in ("moe_guide", "ir") and similarity is None:
            raise ValueError(f"method {method!r} needs a similarity model")
        self.method = method
        self.schedule = schedule
        self.similarity = similarity
        self.online = online
        #: Global env steps added so far (= the ``t`` of beta_t).
        self.env_steps = 0
        #: R_sim evaluations ever made, one per added transition.
        self.num_r_sim_computed = 0
        self._episode_r_sim: dict[str, float] = {}
        self.reset_iteration_stats()

    # ------------------------------------------------------------------ adding
    def add(self, episodes) -> None:
        episodes = episodes if isinstance(episodes, list) else [episodes]
        steps = sum(len(eps) for eps in episodes)
        if self.similarity is not None and steps:
            self._attach_r_sim([eps for eps in episodes if len(eps)])
        self.env_steps += steps
        super().add(episodes)

    def _score_episodes(self, episodes: list, next_obs: np.ndarray) -> list[np.ndarray]:
        """R_sim of every incoming transition (one model call), split per episode chunk; records the stats."""
        r_sim = self.similarity(next_obs)
        self.num_r_sim_computed += len(r_sim)
        self._iter["added_r_sim_sum"] += float(r_sim.sum())
        self._iter["added"] += len(r_sim)
        per_episode = np.split(r_sim, np.cumsum([len(eps) for eps in episodes])[:-1])
        for eps, values in zip(episodes, per_episode):
            total = self._episode_r_sim.pop(eps.id_, 0.0) + float(values.sum())
            if eps.is_done:
                self._iter["episode_r_sim_returns"].append(total)
            else:
                self._episode_r_sim[eps.id_] = total
        return per_episode

    def _attach_r_sim(self, episodes: list) -> None:
        next_obs = [np.asarray(eps.get_observations(slice(1, len(eps) + 1)), dtype=np.float32) for eps in episodes]
        for eps, values in zip(episodes, self._score_episodes(episodes, np.concatenate(next_obs))):
            # Same lookback as the episode's other per-step columns, so that chunks
            # concatenate (concat_episode extends every extra_model_outputs key).
            lookback = next(iter(eps.extra_model_outputs.values())).lookback if eps.extra_model_outputs else 0
            data = np.concatenate([np.zeros(lookback, np.float32), values])
            eps.extra_model_outputs[R_SIM] = InfiniteLookbackBuffer(data=data if eps.is_numpy else list(data), lookback=lookback)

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
            intrinsic, beta, keep_env = bonus
            self._shape_rewards(sampled, intrinsic, beta, keep_env=keep_env)
        if not wants_extras and kwargs.get("include_extra_model_outputs"):
            for eps in sampled:
                for key in [k for k in eps.extra_model_outputs if k not in _BUFFER_COLUMNS]:
                    del eps.extra_model_outputs[key]
        return sampled

    def _sampled_bonus(self, r_sim, transitions):
        """The method's intrinsic reward for a sampled batch, recorded in the stats.

        ``r_sim()`` returns the batch's stored R_sim, ``transitions()`` its
        ``(obs, actions, next_obs)`` (for RND/ICM); each is called only if the method needs it.
        Returns ``(intrinsic, beta, keep_env)`` -- the reward becomes
        ``keep_env * r_env + beta * intrinsic`` -- or None if it stays ``r_env``.
        """
        beta = self.current_beta()
        if self.method in ("moe_guide", "ir", "er") and self.similarity is not None:
            values = np.asarray(r_sim())
            self._record_sample(values.astype(np.float64), beta if self.method != "er" else 0.0)
            return None if self.method == "er" else (values, beta, self.method == "moe_guide")
        if self.method in ("er_rnd", "er_icm"):
            if self.online is None:
                raise RuntimeError(f"method {self.method!r}: no RND/ICM module attached to the buffer (set buffer.online)")
            values = self.online.reward_and_update(*transitions()).astype(np.float64)
            self._record_sample(values, beta)
            return values, beta, True
        return None

    def _stored_r_sim(self) -> np.ndarray:
        """R_sim of the transitions the prioritized buffer just drew, in sample order."""
        values = np.empty(len(self._last_sampled_indices), dtype=np.float64)
        for i, tree_idx in enumerate(self._last_sampled_indices):
            episode_idx, ts = self._indices[self._tree_idx_to_sample_idx[tree_idx]][:2]
            column = self.episodes[episode_idx - self._num_episodes_evicted].extra_model_outputs[R_SIM]
            values[i] = column.data[column.lookback + ts]
        return values

    def current_beta(self) -> float:
        """beta at the current global env step (``ir``: beta0, it does not decay)."""
        if self.method == "ir":
            return self.schedule.beta0
        return self.schedule(self.env_steps)

    @staticmethod
    def _shape_rewards(sampled: list, intrinsic: np.ndarray, beta: float, *, keep_env: bool) -> None:
        # Each sampled episode is one transition with one reward. Written into its reward
        # buffer directly: set_rewards() validates indices per call, ~4 us x 256 per update.
        for eps, r_int in zip(sampled, intrinsic):
            rewards = eps.rewards
            i = rewards.lookback
            r_env = float(rewards.data[i]) if keep_env else 0.0
            rewards.data[i] = r_env + beta * float(r_int)

    def _record_sample(self, intrinsic: np.ndarray, beta: float) -> None:
        self._iter["sampled"] += len(intrinsic)
        self._iter["sampled_r_int_sum"] += float(intrinsic.sum())
        self._iter["sampled_bonus_sum"] += float(beta * intrinsic.sum())

    # ------------------------------------------------------------------ metrics and state
    def reset_iteration_stats(self) -> None:
        self._iter: dict[str, Any] = {
            "added": 0,
            "added_r_sim_sum": 0.0,
            "sampled": 0,
            "sampled_r_int_sum": 0.0,
            "sampled_bonus_sum": 0.0,
            "episode_r_sim_returns": [],
        }

    def pop_iteration_stats(self) -> dict[str, Any]:
        """What happened since the last call: sums and counts, then reset."""
        stats = self._iter
        self.reset_iteration_stats()
        return stats

    def get_guidance_state(self) -> dict[str, Any]:
        state = {"env_steps": self.env_steps, "num_r_sim_computed": self.num_r_sim_computed}
        if self.online is not None:
            state["online"] = self.online.get_state()
        return state

    def set_guidance_state(self, state: dict[str, Any]) -> None:
        self.env_steps = int(state["env_steps"])
        self.num_r_sim_computed = int(state["num_r_sim_computed"])
        if self.online is not None and "online" in state:
            self.online.set_state(state["online"])


class MoEGuideEpisodeReplayBuffer(GuidanceMixin, EpisodeReplayBuffer):
    """RLlib's uniform :class:`EpisodeReplayBuffer` with MoE-GUIDE's intrinsic reward."""


class MoEGuidePrioritizedEpisodeReplayBuffer(GuidanceMixin, PrioritizedEpisodeReplayBuffer):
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
