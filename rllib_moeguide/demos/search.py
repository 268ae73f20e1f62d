"""Cheap black-box search for open-loop oscillator experts (cross-entropy method).

Raffin et al. (2023) tune their open-loop baseline per environment; we only need
*useful imperfect* experts, found in a few CPU minutes. The search optimises, per
actuated joint, amplitude ``a``, phase ``phi`` and offset ``b``, plus the shared
frequency, with a diagonal-Gaussian cross-entropy method: each generation samples
``population`` parameter vectors, scores each by its mean return over
``episodes_per_candidate`` episodes (different initial-state noise, so that a lucky
episode does not win), and refits the Gaussian to the best ``elite`` fraction. PD gains
stay at the paper's kd 0.5; kp is searched too (log scale, starting at the paper's 10).

With ``target_return`` the search looks for an *imperfect* expert of a given quality instead:
each candidate scores ``-|return - target_return|``, so the result is the oscillator whose mean
return is closest to the target (e.g. half of the best tier's, for the imperfect-expert
ablation). ``max_generations`` makes a search reproducible whatever the machine's load (the
wall-time ``budget_seconds`` is not).
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from rllib_moeguide.demos.oscillator import OpenLoopOscillator

__all__ = ["search_oscillator", "SearchResult"]


@dataclass
class SearchResult:
    params: dict
    best_return: float  #: mean return of ``params`` over its evaluation episodes
    evaluations: int
    seconds: float
    history: list  #: (generation, best score, mean score) per generation
    generations: int = 0
    target_return: float | None = None


OBJECTIVES = ("return", "forward")


def _decode(x: np.ndarray, n: int) -> dict:
    amplitude = np.abs(x[:n])
    phase = np.mod(x[n : 2 * n], 2 * math.pi)
    offset = x[2 * n : 3 * n]
    frequency = float(np.clip(abs(x[3 * n]), 0.1, 5.0))
    kp = float(np.clip(np.exp(x[3 * n + 1]), 0.1, 50.0))
    return dict(
        amplitude=amplitude.round(4).tolist(),
        phase=phase.round(4).tolist(),
        offset=offset.round(4).tolist(),
        frequency=round(frequency, 4),
        kp=round(kp, 4),
        kd=0.5,
    )


def evaluate(env, params: dict, *, seed: int, max_steps: int, objective: str = "return") -> float:
    """Score of one episode of the oscillator ``params`` (cut at ``max_steps``).

    ``"return"``: the env's return. ``"forward"``: the torso's forward (x) progress, 0 if the
    episode terminates early -- for envs whose control costs make "fall at once" the
    return-optimal open-loop behaviour (Ant).
    """
    controller = OpenLoopOscillator(**params)
    obs, _ = env.reset(seed=seed)
    controller.reset(env)
    x_start = float(env.unwrapped.data.qpos[0])
    total, terminated = 0.0, False
    for _ in range(max_steps):
        obs, reward, terminated, truncated, _ = env.step(controller.act(obs))
        total += float(reward)
        if terminated or truncated:
            break
    if objective == "forward":
        return 0.0 if terminated else float(env.unwrapped.data.qpos[0]) - x_start
    return total


def _mean_returns(env, candidates: np.ndarray, n: int, *, seed: int, episodes: int, max_steps: int, objective: str):
    """Each candidate's objective, averaged over ``episodes`` evaluation episodes seeded ``seed``, ``seed + 1``, ..."""
    return np.array(
        [
            np.mean(
                [
                    evaluate(env, _decode(c, n), seed=seed + e, max_steps=max_steps, objective=objective)
                    for e in range(episodes)
                ]
            )
            for c in candidates
        ]
    )


def search_oscillator(
    env_id: str,
    *,
    budget_seconds: float = 120.0,
    population: int = 24,
    elite_fraction: float = 0.25,
    episode_steps: int = 1000,
    episodes_per_candidate: int = 2,
    objective: str = "return",
    seed: int = 0,
    target_return: float | None = None,
    max_generations: int | None = None,
    progress: Callable[[int, float, float], None] | None = None,
) -> SearchResult:
    """Search oscillator parameters for ``env_id`` within ``budget_seconds`` of CPU time.

    Args:
        env_id: Gymnasium MuJoCo env id.
        budget_seconds: Stop after the generation that crosses this wall time.
        population: Candidates per generation.
        elite_fraction: Share of candidates the Gaussian is refitted to.
        episode_steps: Steps per evaluation episode (the env's own limit is 1000).
        episodes_per_candidate: Episodes averaged per candidate.
        objective: ``"return"`` or ``"forward"`` (see :func:`evaluate`).
        seed: Seed of the search and of the evaluation episodes.
        target_return: Score candidates by ``-|objective - target_return|`` (an expert of that quality) instead of
            the objective itself (the best expert).
        max_generations: Also stop after this many generations (None: the wall-time budget alone).
        progress: Called as ``progress(generation, best_score_so_far, generation_mean_score)``.
    """
    import gymnasium as gym

    if objective not in OBJECTIVES:
        raise ValueError(f"objective must be one of {list(OBJECTIVES)}, got {objective!r}")
    if target_return is not None and not math.isfinite(target_return):
        raise ValueError(f"target_return must be a finite number, got {target_return!r}")
    if max_generations is not None and max_generations < 1:
        raise ValueError(f"max_generations must be >= 1 or None, got {max_generations!r}")
    env = gym.make(env_id)
    n = int(env.unwrapped.model.nu)
    rng = np.random.default_rng(seed)
    # amplitude, phase, offset per joint; frequency; log kp (starts at the paper's kp 10).
    mean = np.concatenate([np.full(n, 0.5), rng.uniform(0, 2 * math.pi, n), np.zeros(n), [1.0], [math.log(10.0)]])
    std = np.concatenate([np.full(n, 0.3), np.full(n, 1.5), np.full(n, 0.5), [0.5], [0.7]])
    n_elite = max(2, int(round(population * elite_fraction)))
    best_params, best_score, best_return, evaluations, history = None, -math.inf, -math.inf, 0, []
    start = time.perf_counter()
    generation = 0
    while time.perf_counter() - start < budget_seconds and (max_generations is None or generation < max_generations):
        candidates = mean + std * rng.normal(size=(population, len(mean)))
        returns = _mean_returns(
            env,
            candidates,
            n,
            seed=seed + 1000 * generation,
            episodes=episodes_per_candidate,
            max_steps=episode_steps,
            objective=objective,
        )
        scores = returns if target_return is None else -np.abs(returns - target_return)
        evaluations += population * episodes_per_candidate
        order = np.argsort(scores)[::-1]
        if scores[order[0]] > best_score:
            best_score, best_return, best_params = (
                float(scores[order[0]]),
                float(returns[order[0]]),
                _decode(candidates[order[0]], n),
            )
        elite = candidates[order[:n_elite]]
        mean = elite.mean(axis=0)
        std = np.maximum(elite.std(axis=0), 0.02)
        history.append((generation, float(scores.max()), float(scores.mean())))
        if progress is not None:
            progress(generation, best_score, float(scores.mean()))
        generation += 1
    env.close()
    return SearchResult(
        best_params, best_return, evaluations, time.perf_counter() - start, history, generation, target_return
    )
