"""What every guided replay buffer does with rewards, whatever it stores (no RLlib imports).

R_sim is computed **once per transition, when the transition enters the buffer**
(batched over all incoming episode chunks) and stored with it; it is never recomputed.

Which state: R_sim of transition ``(s_t, a_t, r_t, s_{t+1})`` is taken on ``s_{t+1}`` (frame-stacked, with
``s_{t+1-k}`` of the same episode: :class:`~rllib_moeguide.demos.stacking.EpisodeLookback`),
the state the action led to. A reward on ``s_t`` would be the same for every action
taken in ``s_t`` and reach the critic only through bootstrapping one step later; on
``s_{t+1}`` it credits the action that reached the expert-like state directly (the
usual convention for state-based exploration bonuses such as RND). The first state of
an episode is never rewarded, which is harmless: no action led there.

The weight ``beta_t`` is applied at **sample time**, with ``t`` = the global number of
env steps at that moment, so old transitions follow the schedule too, composed by the
method's one declaration (:meth:`rllib_moeguide.methods.Method.compose`)::

    "moe_guide":  r = r_env + beta0 * decay**t * R_sim(s_{t+1})
    "ir":         r = beta0 * R_sim(s_{t+1})       (intrinsic only, no decay)
    "er":         r = r_env                          (R_sim only logged, if a model is set)
    "er_rnd" / "er_icm": r = r_env + beta0 * decay**t * r_int, with r_int from an
        online RND / ICM module, computed on the sampled batch (it changes as the module
        trains on those batches) -- not stored.

Only ``n_step = 1`` is supported (the paper's setting): with n-step returns RLlib's
buffers discount rewards internally, and a stored per-step column is not discounted with
them; the config's validation rejects ``n_step > 1``.

:class:`GuidanceMixin` holds this logic; :mod:`.episode` (RLlib's episode buffers) and
:mod:`.flat` (the fast path's arrays) store transitions and call it.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from rllib_moeguide.demos.stacking import EpisodeLookback
from rllib_moeguide.intrinsic import NOVELTY_MODES, OnlineIntrinsicReward, RecentVisits, RegionCounts, SimilarityReward
from rllib_moeguide.intrinsic.novelty import DEFAULT_NOVELTY_WINDOW, check_window
from rllib_moeguide.methods import Method, get_method, method_names
from rllib_moeguide.rewards import BetaSchedule

__all__ = ["GuidanceMixin", "REWARD_COMPOSITIONS"]

#: The methods whose reward compositions differ (``*_pretrain`` compose like ``er`` / ``ir``), for tests that try each.
REWARD_COMPOSITIONS = tuple(name for name in method_names() if not get_method(name).must_pretrain)


class GuidanceMixin:
    """The intrinsic-reward logic shared by every guided buffer (RLlib's episode buffers, the flat one).

    Call :meth:`configure_guidance` once after construction. State that must survive a
    restore (env-step counter, lifetime counts) is read and written through
    :meth:`get_guidance_state` / :meth:`set_guidance_state` by the algorithm; it is not
    part of the buffer's own (optional) checkpoint state.
    """

    def configure_guidance(
        self,
        *,
        method: str | Method,
        schedule: BetaSchedule,
        similarity: SimilarityReward | None = None,
        online: OnlineIntrinsicReward | None = None,
        novelty: str | None = None,
        regions: RegionCounts | None = None,
        novelty_window: int = DEFAULT_NOVELTY_WINDOW,
    ) -> None:
        """Set what the buffer adds to rewards: ``method``'s composition (a
        :class:`~rllib_moeguide.methods.Method` or its
        name). ``online`` (RND/ICM) may be attached later, as ``buffer.online``.

        ``novelty`` (``"episodic"`` / ``"lifetime"`` / ``"recent"``) multiplies each transition's
        R_sim, as it enters, by its region's decay factor from ``regions``
        (:mod:`rllib_moeguide.intrinsic.novelty`), with visit counts per episode (continuing
        across its chunks), over the whole run, or over the episode's last ``novelty_window`` steps.
        """
        spec = method if isinstance(method, Method) else get_method(method)
        if spec.uses_similarity and similarity is None:
            raise ValueError(f"method {spec.name!r} needs a similarity model")
        if novelty is not None and (novelty not in NOVELTY_MODES or regions is None or similarity is None):
            raise ValueError(
                f"novelty must be one of {list(NOVELTY_MODES)} with regions and a similarity model, got {novelty!r}"
            )
        self.method_spec = spec
        self.method = spec.name
        self.schedule = schedule
        self.similarity = similarity
        self.online = online
        # Frame stacking: each incoming state's pair, k env steps back in its episode (kept across its chunks).
        self._lookback = (
            EpisodeLookback(similarity.frame_offset) if similarity is not None and similarity.stacked else None
        )
        if novelty == "recent":
            check_window(novelty_window)  # now, not when the first episode arrives
        self.novelty, self.regions, self.novelty_window = novelty, regions, novelty_window
        # Episodic / recent novelty: visits per open episode (a dict, or a RecentVisits window).
        self._episode_counts: dict[str, Any] = {}
        #: Global env steps added so far (= the ``t`` of beta_t).
        self.env_steps = 0
        #: R_sim evaluations ever made, one per added transition.
        self.num_r_sim_computed = 0
        # Running totals of episodes whose last chunk has not arrived, and the finished ones' records.
        self._open_episodes: dict[str, dict[str, Any]] = {}
        self._finished: list[dict[str, Any]] = []
        self.reset_iteration_stats()

    # ------------------------------------------------------------------ adding
    def _score_episodes(self, episodes: list, next_obs: np.ndarray) -> list[np.ndarray]:
        """R_sim of every incoming transition (one model call), split per episode chunk; records the stats."""
        previous = None
        if self._lookback is not None:  # the episodes' own earlier states, as they arrive: no second pass
            previous = np.concatenate(
                [
                    self._lookback.previous(
                        eps.id_,
                        int(getattr(eps, "t_started", 0)),
                        np.asarray(eps.get_observations(slice(0, len(eps) + 1)), dtype=np.float32),
                        bool(eps.is_done),
                    )
                    for eps in episodes
                ]
            )
        r_sim = self.similarity(next_obs) if previous is None else self.similarity(next_obs, previous)
        self.num_r_sim_computed += len(r_sim)
        per_episode = np.split(r_sim, np.cumsum([len(eps) for eps in episodes])[:-1])
        if self.novelty is not None:
            per_episode = self._decay_by_region(
                episodes,
                per_episode,
                np.split(self.regions.keys(next_obs), np.cumsum([len(eps) for eps in episodes])[:-1]),
            )
            r_sim = np.concatenate(per_episode)
        self._iter["added_r_sim_sum"] += float(r_sim.sum())
        self._iter["added"] += len(r_sim)
        return per_episode

    def _decay_by_region(
        self, episodes: list, per_episode: list[np.ndarray], keys: list[np.ndarray]
    ) -> list[np.ndarray]:
        """R_sim times its region's decay factor, chunk by chunk in arrival order."""
        decayed = []
        for eps, values, chunk_keys in zip(episodes, per_episode, keys):
            if self.novelty == "lifetime":
                counts = self.regions.lifetime
            elif self.novelty == "recent":
                counts = self._episode_counts.get(eps.id_)
                if counts is None:
                    counts = self._episode_counts[eps.id_] = RecentVisits(self.novelty_window)
            else:
                counts = self._episode_counts.setdefault(eps.id_, {})
            factors = self.regions.visit(chunk_keys, counts)
            if self.novelty != "lifetime" and eps.is_done:
                del self._episode_counts[eps.id_]
            self._iter["added_novelty_factor_sum"] += float(factors.sum())
            decayed.append((values * factors).astype(values.dtype))
        return decayed

    def _score_online(
        self, episodes: list, obs: np.ndarray, actions: np.ndarray, next_obs: np.ndarray
    ) -> list[np.ndarray]:
        """RND/ICM's reward of every incoming transition as the module scores it now (for the episode records only)."""
        r_int = self.online.score(obs, actions, next_obs)
        return np.split(r_int, np.cumsum([len(eps) for eps in episodes])[:-1])

    def _track_episodes(self, episodes: list, intrinsic: list[np.ndarray] | None) -> None:
        """Fold incoming chunks (before ``env_steps`` counts them) into their episodes; finished ones become records.

        A record (see :meth:`pop_episode_records`) holds the episode's extrinsic return (the
        env's rewards, as stored), its length, its intrinsic return (sum of R_sim, or of
        RND/ICM's reward at entry; None without either), the checkpoints it reached and where
        its body ended up in x (``x_progress``; both from the sparse envs' last ``info``, None
        elsewhere) and ``env_steps``, the env steps added up to its last
        step -- exact with one env copy; with several, chunks of one sample batch are
        counted in the order they arrive.
        """
        steps = self.env_steps
        for i, eps in enumerate(episodes):
            steps += len(eps)
            total = self._open_episodes.pop(eps.id_, None) or {"return": 0.0, "length": 0, "intrinsic_return": 0.0}
            total["return"] += float(np.sum(np.asarray(eps.get_rewards(), dtype=np.float64)))
            total["length"] += len(eps)
            if intrinsic is not None:
                total["intrinsic_return"] += float(intrinsic[i].sum())
            if not eps.is_done:
                self._open_episodes[eps.id_] = total
                continue
            if intrinsic is None:
                total["intrinsic_return"] = None
            elif self.similarity is not None:
                self._iter["episode_r_sim_returns"].append(total["intrinsic_return"])
            info = eps.get_infos(-1)
            info = info if isinstance(info, dict) else {}
            checkpoints, x_progress = info.get("checkpoints_reached"), info.get("x_progress")
            self._finished.append(
                {
                    "env_steps": steps,
                    **total,
                    "checkpoints": None if checkpoints is None else int(checkpoints),
                    "x_progress": None if x_progress is None else float(x_progress),
                }
            )

    def pop_episode_records(self) -> list[dict[str, Any]]:
        """The episodes finished since the last call, oldest first: ``env_steps``, ``return``, ``length``,
        ``intrinsic_return``, ``checkpoints``, ``x_progress``."""
        records, self._finished = self._finished, []
        return records

    # ------------------------------------------------------------------ sampling
    def _sampled_bonus(self, r_sim, transitions):
        """The method's intrinsic reward for a sampled batch, recorded in the stats.

        ``r_sim()`` returns the batch's stored R_sim, ``transitions()`` its
        ``(obs, actions, next_obs)`` (for RND/ICM); each is called only if the method needs it.
        Returns ``(intrinsic, beta)`` -- the reward becomes ``method_spec.compose(r_env, intrinsic, beta)`` --
        or None if it stays ``r_env`` (an ER method; a similarity model given to it only logs R_sim).
        """
        spec = self.method_spec
        beta = self.current_beta()
        if spec.intrinsic in ("rnd", "icm"):
            if self.online is None:
                raise RuntimeError(
                    f"method {self.method!r}: no RND/ICM module attached to the buffer (set buffer.online)"
                )
            values = self.online.reward_and_update(*transitions()).astype(np.float64)
            self._record_sample(values, beta)
            return values, beta
        if self.similarity is not None:
            values = np.asarray(r_sim())
            self._record_sample(values.astype(np.float64), beta if spec.pays_intrinsic else 0.0)
            return (values, beta) if spec.pays_intrinsic else None
        return None

    def current_beta(self) -> float:
        """beta at the current global env step (a method that does not decay, ``ir``: beta0)."""
        return self.method_spec.beta(self.schedule, self.env_steps)

    def _record_sample(self, intrinsic: np.ndarray, beta: float) -> None:
        self._iter["sampled"] += len(intrinsic)
        self._iter["sampled_r_int_sum"] += float(intrinsic.sum())
        self._iter["sampled_bonus_sum"] += float(beta * intrinsic.sum())

    # ------------------------------------------------------------------ metrics and state
    def reset_iteration_stats(self) -> None:
        self._iter: dict[str, Any] = {
            "added": 0,
            "added_r_sim_sum": 0.0,
            "added_novelty_factor_sum": 0.0,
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
        if self.regions is not None:
            state["regions"] = self.regions.get_state()
        return state

    def set_guidance_state(self, state: dict[str, Any]) -> None:
        self.env_steps = int(state["env_steps"])
        self.num_r_sim_computed = int(state["num_r_sim_computed"])
        if self.online is not None and "online" in state:
            self.online.set_state(state["online"])
        if self.regions is not None and "regions" in state:
            self.regions.set_state(state["regions"])
