"""Roll out a trained policy from an RLlib checkpoint of this plugin's SAC (demo source ``policy:``)."""

from __future__ import annotations

import os
import pickle

import numpy as np

__all__ = ["CheckpointPolicy", "ModulePolicy", "SNAPSHOT_INFO"]

# Beside an RLModule snapshot (``ci/train_expert.py``'s ``best/``): env steps trained, evaluation returns.
SNAPSHOT_INFO = "snapshot.json"

_MODULE_SUBDIR = os.path.join("learner_group", "learner", "rl_module", "default_policy")


class ModulePolicy:
    """An RLModule's actor (this plugin's SAC) as a demonstration controller (``reset(env)`` / ``act(obs)``).

    Args:
        module: The RLModule (e.g. ``algo.get_module()`` of a running algorithm: evaluation during training).
        deterministic: Act with the mean action (tanh-squashed) instead of sampling.
    """

    def __init__(self, module, deterministic: bool = True) -> None:
        self.module = module
        self.deterministic = bool(deterministic)
        self.dist_cls = module.get_inference_action_dist_cls()
        self.path = None

    def seed(self, seed: int) -> None:
        """Seed the action sampling of the next episode (``rollout`` calls it per episode; stochastic only).

        Sampling uses torch's global generator, so this reseeds it (``torch.manual_seed``)."""
        if not self.deterministic:
            import torch

            torch.manual_seed(seed)

    def reset(self, env) -> None:
        space = getattr(self.module, "observation_space", None)
        if space is not None and tuple(space.shape) != tuple(env.observation_space.shape):
            where = f"policy checkpoint {self.path!r}" if self.path else "the policy"
            raise ValueError(
                f"{where} was trained on observations of shape {tuple(space.shape)}, "
                f"{env.spec.id if env.spec else 'this env'} has {tuple(env.observation_space.shape)} (--env "
                "does not match the checkpoint)"
            )
        self._low, self._high = env.action_space.low, env.action_space.high

    def act(self, obs: np.ndarray) -> np.ndarray:
        import torch

        with torch.no_grad():
            out = self.module.forward_inference({"obs": torch.as_tensor(np.asarray(obs, np.float32)[None])})
            dist = self.dist_cls.from_logits(out["action_dist_inputs"])
            action = (dist.to_deterministic() if self.deterministic else dist).sample()[0].numpy()
        # SAC acts in [-1, 1] (RLlib normalises actions); map to the env's bounds.
        action = np.clip(action, -1.0, 1.0)
        return (self._low + (action + 1.0) * 0.5 * (self._high - self._low)).astype(np.float32)


class CheckpointPolicy(ModulePolicy):
    """The actor of a checkpoint of this plugin's SAC, as a demonstration controller.

    Args:
        path: An algorithm checkpoint directory (``algo.save_to_path``), or an RLModule checkpoint
            (``module.save_to_path``; e.g. the ``best/`` snapshot ``ci/train_expert.py`` keeps).
        deterministic: Act with the mean action (tanh-squashed) instead of sampling.
    """

    def __init__(self, path: str, deterministic: bool = True) -> None:
        from ray.rllib.core.rl_module.rl_module import RLModule

        module_path = os.path.join(path, _MODULE_SUBDIR)
        if not os.path.isdir(module_path):
            if not os.path.isfile(os.path.join(path, "module_state.pkl")):
                raise FileNotFoundError(
                    f"policy checkpoint {path!r}: no RLModule at {module_path!r} nor an RLModule checkpoint at "
                    f"{path!r} "
                    "(expected an algorithm or RLModule checkpoint of this plugin's SAC)"
                )
            module_path = path
        # absolute: RLlib hands a relative path to pyarrow as a URI ("URI has empty scheme")
        super().__init__(RLModule.from_checkpoint(os.path.abspath(module_path)), deterministic)
        self.module.eval()
        self.path = os.path.abspath(path)
        self.training = _training_log(path)
        self.snapshot = _snapshot_info(path)
        # A snapshot says how long its policy trained; an algorithm checkpoint's state file does.
        snapshot_steps = (self.snapshot or {}).get("env_steps")
        self.steps_trained = snapshot_steps if isinstance(snapshot_steps, int) else _steps_trained(path)


def _training_log(path: str) -> dict | None:
    """The end of ``ci/train_expert.py``'s progress.csv beside the checkpoint, if there is one."""
    import csv

    log = os.path.join(os.path.dirname(os.path.abspath(path)), "progress.csv")
    try:
        with open(log) as handle:
            rows = list(csv.DictReader(handle))
        last = rows[-1]
        return {
            "log": log,
            "minutes": float(last["minutes"]),
            "env_steps": int(last["env_steps"]),
            "episode_return_mean": float(last["episode_return_mean"]),
            "best_episode_return_mean": max(float(r["episode_return_mean"]) for r in rows),
        }
    except (OSError, IndexError, KeyError, ValueError):  # no log (a checkpoint from elsewhere): nothing to report
        return None


def _snapshot_info(path: str) -> dict | None:
    """What ``ci/train_expert.py`` wrote beside a ``best/`` snapshot (env steps, evaluation returns), if anything."""
    import json

    try:
        with open(os.path.join(path, SNAPSHOT_INFO)) as handle:
            info = json.load(handle)
        return info if isinstance(info, dict) else None
    except (OSError, ValueError):
        return None


def _steps_trained(path: str) -> int | None:
    """Env steps sampled by the checkpointed algorithm, if its state file says so."""
    try:
        with open(os.path.join(path, "algorithm_state.pkl"), "rb") as handle:
            state = pickle.load(handle)
        return int(state["moe_guide"]["guidance"]["env_steps"])
    except Exception:  # other algorithms, other formats: unknown is an honest answer
        return None
