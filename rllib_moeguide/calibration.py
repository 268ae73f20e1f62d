"""Thresholds from data: the library part of ``python -m rllib_moeguide.tools.calibrate``.

The paper names manual threshold choice as MoE-GUIDE's main limitation. The rule here
compares the similarity-model loss of

* **held-out demonstration states** -- the states the gap skipped (with ``gap > 1``), or a
  seeded 20 % of the states (``gap = 1``), which the model never saw, and
* **states of a random policy** (or any other non-expert states),

and suggests

    l_min = q_{min_quantile}(held-out demo losses)     (default 0.95: 95 % of unseen expert
                                                        states get the full reward)
    l_max = q_{max_quantile}(random-state losses)      (default 0.5: the typical random state
                                                        gets nothing; states between are shaped)

(raised to 1.5 x ``l_min``, with a warning, if the sets overlap so much that it would fall at or below it). How
separable the two sets are is the ROC AUC of their losses (1 = perfectly, 0.5 = not at all).
``l_min="auto"`` / ``l_max="auto"`` in ``.moe_guide(...)`` apply the same rule when the
algorithm is built. Pure numpy; no Ray.
"""

from __future__ import annotations

import warnings
from dataclasses import dataclass

import numpy as np

from rllib_moeguide.demos import Demonstrations
from rllib_moeguide.rewards import RewardMapping

__all__ = [
    "Calibration",
    "suggest_thresholds",
    "split_held_out",
    "RandomPolicy",
    "ZeroPolicy",
    "dominant_features",
    "roc_auc",
    "quantiles",
    "with_observed_features",
    "probe_states",
    "observes_velocities",
    "score_probes",
    "REWARDED_SHARE",
    "OVERLAP_FACTOR",
]

#: When the sets overlap (the random-state quantile at or below l_min), l_max becomes this multiple of l_min.
OVERLAP_FACTOR = 1.5

#: A state counts as "rewarded" when R_sim >= this share of the mapping's scale (kappa): e^-91 is not a reward.
REWARDED_SHARE = 0.01


@dataclass
class Calibration:
    l_min: float
    l_max: float
    auc: float
    held_out_quantiles: dict
    other_quantiles: dict
    held_out_rewarded: float
    other_rewarded: float
    num_held_out: int
    num_other: int
    overlapping: bool
    #: The random-state quantile before it was raised (equals ``l_max`` unless ``overlapping``).
    other_quantile_loss: float

    def warning(self) -> str | None:
        """A sentence for the user when the rule had to fall back (the sets overlap), else None."""
        if not self.overlapping:
            return None
        return (
            "the held-out demo and random-policy losses overlap: the random-state quantile "
            f"({self.other_quantile_loss:.4g}) is at "
            f"or below l_min ({self.l_min:.4g}), so l_max was raised to {OVERLAP_FACTOR:g} x l_min "
            f"({self.l_max:.4g}) and the band pays "
            f"{self.other_rewarded:.0%} of random-policy states -- more a bonus for such states than a "
            "direction. A narrower "
            "bottleneck, more experts, other quantiles (auto_min_quantile, auto_max_quantile) or explicit "
            "l_min / l_max change that."
        )


def _quantiles(values: np.ndarray) -> dict:
    qs = (0.05, 0.25, 0.5, 0.75, 0.9, 0.95)
    return {f"p{int(q * 100)}": float(v) for q, v in zip(qs, np.quantile(values, qs))}


def suggest_thresholds(
    held_out_losses: np.ndarray,
    other_losses: np.ndarray,
    *,
    min_quantile: float = 0.95,
    max_quantile: float = 0.5,
    steepness: float = 100.0,
) -> Calibration:
    """Thresholds from loss samples by the quantile rule of the module docstring.

    Args:
        held_out_losses: ``(n,)`` losses of demonstration states the model was not fitted on.
        other_losses: ``(m,)`` losses of non-expert states (e.g. a random policy's).
        min_quantile: Quantile of ``held_out_losses`` used as ``l_min``.
        max_quantile: Quantile of ``other_losses`` used as ``l_max``.
        steepness: ``s`` used to report the reward shares.
    """
    for name, q in (("min_quantile", min_quantile), ("max_quantile", max_quantile)):
        if not 0 < q < 1:
            raise ValueError(f"{name} must be in (0, 1), got {q}")
    held_out = np.asarray(held_out_losses, dtype=np.float64)
    other = np.asarray(other_losses, dtype=np.float64)
    if held_out.size == 0 or other.size == 0:
        raise ValueError(f"need losses of both sets, got {held_out.size} held-out and {other.size} other states")
    l_min = float(np.quantile(held_out, min_quantile))
    l_max = other_quantile_loss = float(np.quantile(other, max_quantile))
    overlapping = l_max <= l_min
    if overlapping:
        l_max = l_min * OVERLAP_FACTOR + 1e-12
    mapping = RewardMapping(l_min, l_max, steepness=steepness, scale=1.0)
    return Calibration(
        l_min=l_min,
        l_max=l_max,
        auc=roc_auc(held_out, other),
        held_out_quantiles=_quantiles(held_out),
        other_quantiles=_quantiles(other),
        held_out_rewarded=float((mapping(held_out) >= REWARDED_SHARE).mean()),
        other_rewarded=float((mapping(other) >= REWARDED_SHARE).mean()),
        num_held_out=int(held_out.size),
        num_other=int(other.size),
        overlapping=overlapping,
        other_quantile_loss=other_quantile_loss,
    )


def split_held_out(demos: Demonstrations, gap: int, seed: int = 0) -> tuple[np.ndarray, np.ndarray]:
    """(training states, held-out states): the gap's kept / skipped states, or a seeded 80/20 split for gap 1."""
    if gap > 1:
        keep = np.zeros(len(demos), dtype=bool)
        for start, length in zip(demos.episode_starts, demos.episode_lengths):
            keep[start : start + length : gap] = True
    else:
        keep = np.random.default_rng(seed).random(len(demos)) >= 0.2
    return demos.states[keep], demos.states[~keep]


class RandomPolicy:
    """Uniform random actions, seeded (a demo-rollout controller)."""

    def __init__(self, seed: int) -> None:
        self._rng = np.random.default_rng(seed)

    def reset(self, env) -> None:
        self._space = env.action_space

    def act(self, obs=None) -> np.ndarray:
        return self._rng.uniform(self._space.low, self._space.high).astype(np.float32)


class ZeroPolicy:
    """All-zero actions (a do-nothing controller): for MuJoCo bodies, the states of standing still or collapsing."""

    def reset(self, env) -> None:
        self._zero = np.zeros(env.action_space.shape, dtype=np.float32)

    def act(self, obs=None) -> np.ndarray:
        return self._zero


def with_observed_features(states: np.ndarray, unobserved=()) -> np.ndarray:
    """``states`` without the rows that observe none of the features outside ``unobserved`` (partly hidden
    demonstrations:
    a model can score no such row)."""
    states = np.asarray(states)
    seen = np.setdiff1d(np.arange(states.shape[1]), list(unobserved))
    return states[~np.isnan(states[:, seen]).all(axis=1)]


#: The band is called blind to the direction of the demonstrated motion when it pays the demonstrations' postures with
#: their velocities negated (:func:`probe_states`' ``"demo poses, velocities negated"``) at least this share of what
#: it pays held-out demonstration states, per state. Chosen after seeing HalfCheetah's ablations (bench/ablations):
#: the two arms whose bands paid that 0.97-1.01 of the demonstrations' pay (one demonstration; velocities unobserved)
#: lost the default arm's lead, the default's band paid it 0.05; the imperfect expert's (0.39) and the paper
#: thresholds' (0.48) also lost it, so the rule flags the clear cases only.
DIRECTION_BLIND_SHARE = 0.5
#: The evidence both band checks cite when a stacked band pays a held pose (bench/ablations, motion_bands_heldpose,
#: and the follow-up arm trained with frame_offset 2: it bounds the held pose in the band, not a return gain).
HELD_POSE_EVIDENCE = (
    "HalfCheetah without velocities: a held pose paid 0.94 per state at frame_offset 1, 0.25 at 2, held-out "
    "demonstration states 0.97 at both; trained 100k env steps, both ended level with ER-only (frame_offset 2: "
    "4507 ± 364, 1: 4658 ± 321, ER-only 4200 ± 541), so a bounded held pose is a tighter band, not a promise of "
    "return (bench/ablations)"
)
#: The evidence both band checks cite when demonstrations that observe the velocities are stacked (bench/ablations,
#: issue 59's M2 arm): the change features loosened the band and the agents ran slower.
STACKED_VELOCITIES_EVIDENCE = (
    "HalfCheetah's full data stacked ended at 3973 ± 147 against 5210 ± 502 plain, its band paying random-policy "
    "states 0.49 per state against 0.34 (bench/ablations)"
)


def observes_velocities(velocities: slice | None, unobserved=()) -> bool:
    """Whether demonstrations with these ``unobserved`` feature indices observe every velocity feature of the env
    (``velocities``, :func:`rllib_moeguide.envs.reset.velocity_features`; None: unknown, so False)."""
    return velocities is not None and not set(range(velocities.start, velocities.stop)) & set(unobserved)


#: :func:`probe_states`' names of the demonstrated poses held still and run backwards.
STILL_PROBE, BACKWARDS_PROBE = "demo poses, velocities zeroed", "demo poses, velocities negated"


def probe_states(
    demo_states: np.ndarray, velocities: slice | None = None, changes: slice | None = None
) -> dict[str, np.ndarray]:
    """Degenerate states a guided agent could settle in instead of doing the task, built from the demonstrations.

    * ``"demo mean state"`` -- the average demonstration state (the centre of an oscillation: a mid-pose);
    * ``"demo poses, velocities zeroed"`` -- every demonstration state with its joint-velocity features
      (``velocities``, e.g. :func:`rllib_moeguide.envs.reset.velocity_features`) set to 0: the expert's poses, held
      still;
    * ``"demo poses, velocities negated"`` -- the same poses with those features negated: the demonstrated motion run
      backwards. A band that pays these about as much as the demonstrations cannot tell the motion's direction
      (:data:`DIRECTION_BLIND_SHARE`), e.g. when the demonstrations never observed their velocities.

    Frame-stacked states (:mod:`rllib_moeguide.demos.stacking`): ``changes`` names their change features
    ``s_t - s_{t-k}``, zeroed with the velocities when held still and negated with them when run backwards; without
    ``velocities`` the change features alone make both probes.

    A zero-action rollout in the env (:class:`ZeroPolicy`) is the fourth probe; it needs the env.
    """
    states = np.asarray(demo_states, dtype=np.float32)
    with warnings.catch_warnings():  # a feature no demonstration observes has no mean: NaN, as unobserved
        warnings.simplefilter("ignore", RuntimeWarning)
        probes = {"demo mean state": np.nanmean(states, axis=0, keepdims=True).astype(np.float32)}
    moving = [part for part in (velocities, changes) if part is not None]
    if moving:
        still, backwards = states.copy(), states.copy()
        for part in moving:
            still[:, part] = 0.0
            backwards[:, part] *= -1.0
        probes[STILL_PROBE] = still
        probes[BACKWARDS_PROBE] = backwards
    return probes


def score_probes(
    model, mapping: RewardMapping, probes: dict[str, np.ndarray], episode_length: int | None = None
) -> list[dict]:
    """Loss and reward of each probe set under ``mapping``.

    Returns:
        One dict per probe: ``name``, ``n``, ``loss_p50``, ``reward_mean``, ``rewarded`` (share with
        R_sim >= :data:`REWARDED_SHARE` x scale) and, with ``episode_length``, ``pose_episode_r_sim``:
        the R_sim an episode of holding the probe's median-reward state would collect (episode
        length x that reward; what a pose can earn against the task's return), and
        ``pose_episode_r_sim_novelty``: the same under ``novelty="episodic"`` (power 0.5), and
        ``pose_episode_r_sim_recent``: under ``novelty="recent"`` with the default window.
    """
    rows = []
    for name, states in probes.items():
        losses = model.loss(states)
        rewards = np.asarray(mapping(losses), dtype=np.float64)
        row = {
            "name": name,
            "n": int(len(states)),
            "loss_p50": float(np.median(losses)),
            "reward_mean": float(rewards.mean()),
            "rewarded": float((rewards >= REWARDED_SHARE * mapping.scale).mean()) if mapping.scale > 0 else 0.0,
        }
        if episode_length is not None:
            row["pose_episode_r_sim"] = float(episode_length * np.median(rewards))
            # ... and with novelty="episodic" (power 0.5): the pose is one region, its n-th step pays n**-0.5.
            row["pose_episode_r_sim_novelty"] = float(
                np.median(rewards) * np.sum(np.arange(1, episode_length + 1) ** -0.5)
            )
            # ... and with novelty="recent": the n-th step pays min(n, window)**-0.5.
            from rllib_moeguide.intrinsic.novelty import DEFAULT_NOVELTY_WINDOW

            steps = np.minimum(np.arange(1, episode_length + 1), DEFAULT_NOVELTY_WINDOW)
            row["pose_episode_r_sim_recent"] = float(np.median(rewards) * np.sum(steps**-0.5))
        rows.append(row)
    return rows


def dominant_features(model, states: np.ndarray, demo_states: np.ndarray, top: int = 5) -> list[dict]:
    """The ``top`` features carrying the largest shares of ``states``' reconstruction error.

    Returns:
        ``[{"index", "share", "demo_std"}]``, largest share first; ``demo_std`` is the
        feature's spread in the demonstrations (raw units).
    """
    scored = np.setdiff1d(
        np.arange(model.obs_dim), getattr(model, "unobserved_features", ())
    )  # no share for what no demo observed
    errors = model.feature_errors(states)[:, scored]
    with warnings.catch_warnings():  # a feature missing from every one of `states`: no error, share 0
        warnings.simplefilter("ignore", RuntimeWarning)
        per_feature = np.nan_to_num(np.nanmean(errors, axis=0).astype(np.float64), nan=0.0)
        demo_std = np.nanstd(np.asarray(demo_states, dtype=np.float64)[:, scored], axis=0)
    share = per_feature / per_feature.sum()
    return [
        {"index": int(scored[i]), "share": float(share[i]), "demo_std": float(demo_std[i])}
        for i in np.argsort(-share)[:top]
    ]


def roc_auc(expert_losses: np.ndarray, other_losses: np.ndarray) -> float:
    """Probability that a random non-expert state has a higher loss than a random expert state.

    1.0: the loss separates the two sets perfectly; 0.5: no better than chance. Ties
    count one half (the Mann-Whitney U statistic, computed from ranks in O(n log n)).

    Args:
        expert_losses: ``(n,)`` losses of expert (demonstration) states.
        other_losses: ``(m,)`` losses of other states (e.g. random-policy states).
    """
    a = np.asarray(expert_losses, dtype=np.float64).ravel()
    b = np.asarray(other_losses, dtype=np.float64).ravel()
    if a.size == 0 or b.size == 0:
        raise ValueError(f"roc_auc needs losses in both sets, got {a.size} and {b.size}")
    both = np.concatenate([a, b])
    order = np.argsort(both, kind="mergesort")
    ranks = np.empty(both.size)
    sorted_values = both[order]
    # Average ranks over ties.
    _, first, counts = np.unique(sorted_values, return_index=True, return_counts=True)
    average = first + (counts + 1) / 2.0
    ranks[order] = np.repeat(average, counts)
    rank_sum_other = ranks[a.size :].sum()
    u = rank_sum_other - b.size * (b.size + 1) / 2.0
    return float(u / (a.size * b.size))


def quantiles(values: np.ndarray, qs=(0.05, 0.5, 0.95)) -> np.ndarray:
    """Quantiles of ``values`` (``(len(qs),)``)."""
    return np.quantile(np.asarray(values, dtype=np.float64), qs)
