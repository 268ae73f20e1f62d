"""Roll out an expert in a Gymnasium env and record its states as demonstrations."""

from __future__ import annotations

import time
from collections.abc import Callable

import numpy as np

from rllib_moeguide.checks import is_int
from rllib_moeguide.demos.io import Demonstrations

__all__ = ["rollout", "Rollouts"]


class Rollouts:
    """Recorded episodes: the demonstrations plus what produced them."""

    def __init__(self, demos: Demonstrations, returns: np.ndarray, env_id: str, seconds: float) -> None:
        self.demos = demos
        self.returns = returns
        self.env_id = env_id
        self.seconds = seconds

    def __repr__(self) -> str:
        return (
            f"Rollouts({self.env_id}: {self.demos.num_episodes} episode(s), {len(self.demos)} states, "
            f"return {self.returns.mean():.1f} +- {self.returns.std():.1f})"
        )


def rollout(
    env_id: str,
    controller,
    *,
    episodes: int = 1,
    seed: int = 0,
    max_steps: int | None = None,
    progress: Callable[[int, float], None] | None = None,
) -> Rollouts:
    """Run ``controller`` for ``episodes`` episodes and record every observation.

    Args:
        env_id: A registered Gymnasium env id (e.g. ``"Swimmer-v5"``).
        controller: An object with ``reset(env)`` and ``act(obs) -> action``, and optionally
            ``seed(s)`` (called with episode ``i``'s seed before its reset) (e.g.
            :class:`~rllib_moeguide.demos.oscillator.OpenLoopOscillator`, or
            :class:`~rllib_moeguide.demos.policy.CheckpointPolicy`).
        episodes: Number of episodes; episode ``i`` is reset (env and controller) with seed ``seed + i``. seed: Seed
        of the first episode. max_steps: Cut episodes at this many steps (``None``: the env's own limit). progress:
        Called as ``progress(episode_index, episode_return)`` after each episode.

    Returns:
        :class:`Rollouts` whose demonstrations hold the observations ``s_0 ... s_{T-1}``
        at which the controller acted (the final observation is not recorded: the
        expert never acted there, and for terminated episodes it is a failure state).
    """
    import gymnasium as gym

    import rllib_moeguide.envs  # noqa: F401  (registers the rllib_moeguide/Sparse* ids)

    if not is_int(episodes, minimum=1):
        raise ValueError(f"episodes must be an integer >= 1, got {episodes!r}")
    env = gym.make(env_id)
    start = time.perf_counter()
    recorded, returns = [], []
    try:
        for i in range(episodes):
            obs, _ = env.reset(seed=seed + i)
            if hasattr(controller, "seed"):  # a stochastic controller's own randomness, per episode
                controller.seed(seed + i)
            controller.reset(env)
            states, total, steps, done = [], 0.0, 0, False
            while not done and (max_steps is None or steps < max_steps):
                states.append(np.asarray(obs, dtype=np.float32))
                obs, reward, terminated, truncated, _ = env.step(controller.act(obs))
                total += float(reward)
                steps += 1
                done = terminated or truncated
            recorded.append(np.stack(states))
            returns.append(total)
            if progress is not None:
                progress(i, total)
    finally:
        env.close()
    demos = Demonstrations.from_episodes(recorded, source=f"{env_id} rollouts (seed {seed})")
    return Rollouts(demos, np.array(returns), env_id, time.perf_counter() - start)
