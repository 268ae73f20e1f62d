"""Play a state-only demonstration back in its MuJoCo simulator, to watch it.

A demonstration holds observations, not simulator states: ``obs = qpos[k:], qvel, ...``
(:func:`~rllib_moeguide.envs.reset.observation_layout` finds ``k``, the root positions the
observation leaves out -- x for Hopper/Walker2d/HalfCheetah, x and y for Swimmer and Ant).
:class:`DemoPlayback` writes each recorded observation into the simulator and integrates
the missing root positions from the recorded root velocities (``x += vx * dt``), so the
body moves across the floor as it did when the demonstration was recorded. Features after
``qvel`` (Ant's contact forces) are not state and are ignored. Envs whose observations do
not have that layout (the point mazes, the gridworld) cannot be played back: a clear error.
"""

from __future__ import annotations

from collections.abc import Iterator

import gymnasium as gym
import numpy as np

from rllib_moeguide.envs.reset import observation_layout

__all__ = ["DemoPlayback"]


class DemoPlayback:
    """Write a demonstration episode's observations into ``env``'s simulator, one per step.

    Args:
        env: A Gymnasium MuJoCo env (e.g. ``gym.make("Swimmer-v5", render_mode="rgb_array")``).

    Raises:
        ValueError: the env is not a MuJoCo env whose observations start with ``qpos[k:]``, ``qvel``.
    """

    def __init__(self, env: gym.Env) -> None:
        self.env = env
        obs, _ = env.reset(seed=0)
        self.k = observation_layout(env, obs)  # raises a clear ValueError for other layouts
        sim = env.unwrapped
        self.nq, self.nv = len(sim.data.qpos), len(sim.data.qvel)
        self.obs_dim = int(np.asarray(obs).size)

    def play(self, states: np.ndarray) -> Iterator[int]:
        """Set the simulator to each of ``states`` (``(steps, obs_dim)``) in turn; yields the step index after each.

        Raises:
            ValueError: the states are not this env's observations (another width).
        """
        states = np.asarray(states, dtype=np.float64)
        if states.ndim != 2 or states.shape[1] != self.obs_dim:
            raise ValueError(
                f"DemoPlayback: states of shape {states.shape} are not observations of this env (width {self.obs_dim})"
            )
        sim = self.env.unwrapped
        self.env.reset(seed=0)
        root = np.array(sim.init_qpos[: self.k], dtype=np.float64)
        n = self.nq - self.k
        for i, obs in enumerate(states):
            qvel = obs[n : n + self.nv]
            if i > 0:  # the root positions the observation omits: integrated from the recorded root velocities
                root = root + qvel[: self.k] * sim.dt
            sim.set_state(np.concatenate([root, obs[:n]]), qvel)
            yield i
