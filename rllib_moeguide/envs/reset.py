"""Pretraining by resetting the simulator to expert states (the paper's "+pretraining" methods).

During the first ``pretrain_steps`` env steps, every episode starts from a random
demonstration state instead of the env's own initial state: the joint angles and
velocities of the demonstration observation are written into MuJoCo's ``qpos`` /
``qvel``. Positions that are not in the observation (the x, and for Ant and Swimmer
also y, of the root) come from the env's initial state, so the body respawns at the
start with the expert's posture and motion ("the agent is respawned at the initial
starting point but initialized with the expert's joint angles and velocities").
After the phase, resets are the env's own.

The observation -> (qpos, qvel) layout is found, not assumed: for Gymnasium's MuJoCo
locomotion envs an observation starts with ``qpos[k:]`` followed by ``qvel`` (Ant adds
contact forces after them), where ``k`` is the number of excluded root positions. The
wrapper finds ``k`` on the first reset and raises a clear error for envs whose
observations do not have that layout (it cannot reset those). Features after ``qvel``
(Ant's contact forces) are not state: the simulator recomputes them for the new state.
"""

from __future__ import annotations

from typing import Any

import gymnasium as gym
import numpy as np

from rllib_moeguide.checks import is_int

__all__ = ["ExpertStateReset", "observation_layout", "velocity_features", "can_reset_to_states"]

_CAN_RESET: dict = {}


def can_reset_to_states(env_id: str, **env_kwargs) -> bool:
    """Whether :class:`ExpertStateReset` can write demonstration states into ``env_id``'s simulator (a MuJoCo
    env with ``set_state``).

    Builds the env once per (id, kwargs) and process; an id Gymnasium does not know is False.
    """
    key = (env_id, repr(sorted(env_kwargs.items())))
    if key not in _CAN_RESET:
        if env_id not in gym.registry:
            return False
        env = gym.make(env_id, **env_kwargs)
        try:
            _CAN_RESET[key] = callable(getattr(env.unwrapped, "set_state", None))
        finally:
            env.close()
    return _CAN_RESET[key]


def observation_layout(env: gym.Env, obs: np.ndarray) -> int:
    """Number ``k`` of leading ``qpos`` entries missing from ``obs`` (obs = qpos[k:], qvel, ...).

    Raises:
        ValueError: the env is not a MuJoCo env or its observation has another layout.
    """
    sim = env.unwrapped
    if not (hasattr(sim, "data") and hasattr(sim, "set_state") and hasattr(sim, "init_qpos")):
        raise ValueError(f"ExpertStateReset needs a Gymnasium MuJoCo env with set_state(), got {type(sim).__name__}")
    qpos, qvel = np.asarray(sim.data.qpos), np.asarray(sim.data.qvel)
    obs = np.asarray(obs, dtype=np.float64).ravel()
    for k in range(0, min(4, len(qpos)) + 1):
        n = len(qpos) - k
        if (
            len(obs) >= n + len(qvel)
            and np.allclose(obs[:n], qpos[k:], atol=1e-6)
            and np.allclose(obs[n : n + len(qvel)], qvel, atol=1e-6)
        ):
            return k
    raise ValueError(
        f"cannot reset {sim.spec.id if sim.spec else type(sim).__name__} to demonstration states: its observations "
        f"(dim {len(obs)}) do not start with qpos[k:] (nq={len(qpos)}) followed by qvel (nv={len(qvel)})"
    )


#: ``velocity_features`` answers, per ``(env_id, env kwargs)``: finding them makes (and closes) the MuJoCo env, and one
#: ``build_algo()`` or ``calibrate`` run asks for the same env's up to three times.
_VELOCITY_FEATURES: dict[tuple, slice | None] = {}


def velocity_features(env_id: str, **env_kwargs) -> slice | None:
    """The observation features of a MuJoCo env that are joint velocities (``qvel``), or None for other envs.

    The point mazes (``rllib_moeguide/PointMaze_*-v0``): the ball's ``vx, vy``. The answer is found once per
    ``(env_id, env_kwargs)`` in a process (the env is made and closed) and remembered; kwargs that cannot be
    hashed are not remembered.
    """
    from rllib_moeguide.envs.maze import MAZE_ENVS, VELOCITY_FEATURES

    if env_id in MAZE_ENVS:
        return VELOCITY_FEATURES
    try:
        key = (env_id, tuple(sorted(env_kwargs.items())))
        hash(key)
    except TypeError:
        return _find_velocity_features(env_id, env_kwargs)
    if key not in _VELOCITY_FEATURES:
        _VELOCITY_FEATURES[key] = _find_velocity_features(env_id, env_kwargs)
    return _VELOCITY_FEATURES[key]


def _find_velocity_features(env_id: str, env_kwargs: dict[str, Any]) -> slice | None:
    env = gym.make(env_id, **env_kwargs)
    try:
        obs, _ = env.reset(seed=0)
        try:
            k = observation_layout(env, obs)
        except ValueError:
            return None
        sim = env.unwrapped
        start = len(sim.data.qpos) - k
        return slice(start, start + len(sim.data.qvel))
    finally:
        env.close()


class ExpertStateReset(gym.Wrapper):
    """Start episodes from demonstration states during the first ``pretrain_steps`` steps.

    Args:
        env: A Gymnasium MuJoCo env (observations ``qpos[k:], qvel, ...``).
        states: ``(num_states, obs_dim)`` demonstration observations of this env. A NaN (a joint
            angle or velocity the demonstration did not observe) takes the value the env's own
            reset gave it -- the only value there is; rows that observe no joint at all are skipped.
        pretrain_steps: Length of the phase, in env steps of this env copy (0: never).
        seed: Seed of the choice of demonstration states.
    """

    def __init__(self, env: gym.Env, states: np.ndarray, pretrain_steps: int, *, seed: int | None = None) -> None:
        super().__init__(env)
        states = np.asarray(states, dtype=np.float64)
        if states.ndim != 2 or states.shape[0] == 0:
            raise ValueError(f"states must be a non-empty (num_states, obs_dim) array, got shape {states.shape}")
        obs_shape = env.observation_space.shape
        if obs_shape != (states.shape[1],):
            raise ValueError(
                f"demonstration states have {states.shape[1]} features, the env's observations have shape {obs_shape}"
            )
        if not is_int(pretrain_steps, minimum=0):
            raise ValueError(f"pretrain_steps must be an integer >= 0, got {pretrain_steps!r}")
        self.states = states
        self.pretrain_steps = int(pretrain_steps)
        self.steps = 0
        self.expert_resets = 0
        self._rng = np.random.default_rng(seed)
        self._k: int | None = None
        self._usable: np.ndarray | None = None

    @property
    def pretraining(self) -> bool:
        return self.steps < self.pretrain_steps

    def reset(self, **kwargs) -> tuple[np.ndarray, dict[str, Any]]:
        obs, info = self.env.reset(**kwargs)
        if self._k is None:
            self._k = observation_layout(self.env, obs)
            sim = self.env.unwrapped
            width = len(sim.data.qpos) - self._k + len(sim.data.qvel)
            self._usable = np.flatnonzero(~np.isnan(self.states[:, :width]).all(axis=1))
            if self._usable.size == 0:
                raise ValueError(
                    "no demonstration state observes any joint angle or velocity (all NaN): none can be "
                    "written into the simulator"
                )
        info["expert_reset"] = False
        if self.pretraining:
            obs = self._set_expert_state(self.states[self._rng.choice(self._usable)])
            info["expert_reset"] = True
            self.expert_resets += 1
        return obs, info

    def _set_expert_state(self, state: np.ndarray) -> np.ndarray:
        sim = self.env.unwrapped
        nq, nv = len(sim.data.qpos), len(sim.data.qvel)
        qpos = np.array(sim.data.qpos, dtype=np.float64)  # the respawn: excluded roots as reset
        qvel = np.array(sim.data.qvel, dtype=np.float64)
        joints = state[: nq - self._k + nv]
        observed = ~np.isnan(joints)  # unobserved entries keep the reset's value
        qpos[self._k :] = np.where(observed[: nq - self._k], joints[: nq - self._k], qpos[self._k :])
        qvel = np.where(observed[nq - self._k :], joints[nq - self._k :], qvel)
        sim.set_state(qpos, qvel)
        # Recompute contact forces for the new state (Ant observes them after qpos/qvel):
        # they are derived by the simulator, so they may differ slightly from the demo's.
        import mujoco

        mujoco.mj_rnePostConstraint(sim.model, sim.data)
        return sim._get_obs().astype(self.observation_space.dtype)

    def step(self, action):
        self.steps += 1
        return self.env.step(action)
