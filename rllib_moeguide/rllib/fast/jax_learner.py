"""The learner's side of ``fast_path(update="jax")``: each SAC module's update as one XLA program.

:class:`JaxUpdateMixin` is mixed into :class:`~rllib_moeguide.rllib.fast.learner.MoEGuideSACTorchLearner` (before
``SACTorchLearner``): it builds a :class:`~rllib_moeguide.rllib.fast.jax_update.JaxSACUpdate` per module at its first
update (its networks, optimizers and temperature from torch), runs it on the host batch, logs its stats as the torch
update logs them, writes its state back into torch before a checkpoint (the torch module and optimizers stay the
state's truth) and carries its random key in the Learner state. The torch update never touches it.
"""

from __future__ import annotations

import logging

import gymnasium as gym
import torch
from ray.rllib.utils.typing import ModuleID

from rllib_moeguide.rllib.fast.jax_update import BATCH_KEYS as _JAX_BATCH_KEYS
from rllib_moeguide.rllib.fast.jax_update import JaxSACUpdate
from rllib_moeguide.rllib.fast.module import LinearReLU, MoEGuideSACTorchRLModule

__all__ = ["JaxUpdateMixin", "JAX_KEY_STATE"]

logger = logging.getLogger("rllib_moeguide.rllib.fast.learner")  # the fast learner's log lines, as before the split

#: Learner state key of the JAX update's random key (per module), with ``fast_path(update="jax")``.
JAX_KEY_STATE = "moe_guide_jax_key"
#: The stats the JAX update returns (the torch update's order).
_JAX_STATS = ("actor_loss", "critic_loss", "critic_twin_loss", "alpha_loss", "alpha", "logp", "q_curr", "td_error")


def _numpy(value):
    return value.detach().cpu().numpy() if torch.is_tensor(value) else value


class JaxUpdateMixin:
    """``fast_path(update="jax")`` for a SAC torch learner (see the module docstring); inert with the torch update.

    The learner calls :meth:`_build_jax_updates` in ``build``, :meth:`_jax_update` from ``_uncompiled_update`` when
    ``_jax_enabled``, :meth:`_save_jax_keys` / :meth:`_restore_jax_updates` from ``get_state`` / ``set_state``, and
    keeps ``_jax_timestep`` (the env steps sampled, for the target update) current in
    ``before_gradient_based_update``.
    """

    #: ``fast_path(update="jax")``: each SAC module's update as one XLA program (built at its first update).
    jax_updates: dict[ModuleID, JaxSACUpdate]

    def _build_jax_updates(self) -> None:
        self.jax_updates = {}
        #: random keys of a restored state whose modules had no JAX update yet: set at their first update
        self._pending_jax_keys: dict[ModuleID, object] = {}
        self._jax_enabled = getattr(self.config, "fast_update", "torch") == "jax"
        self._jax_timestep = 0

    def _use_jax_torch_threads(self) -> None:
        """``fast_path(jax_torch_threads=N)``: torch's intra-op threads beside the JAX update (process-wide)."""
        threads = getattr(self.config, "fast_jax_torch_threads", None)
        if threads is None or torch.get_num_threads() == threads:
            return
        logger.info(
            "fast_path(update='jax'): torch's intra-op threads %d -> %d (fast_path(jax_torch_threads=...); the update "
            "runs on XLA's own thread pool)",
            torch.get_num_threads(),
            threads,
        )
        torch.set_num_threads(threads)

    def _jax_update(self, batch: dict):
        """Each module's update by its :class:`JaxSACUpdate`; the stats logged as the torch update logs them."""
        self._compute_off_policyness(batch)
        losses = {}
        for module_id, module_batch in batch.items():
            update = self._jax_update_for(module_id)
            config = self.config.get_config_for_module(module_id)
            due = self._jax_timestep - self.last_update_ts_by_mid[module_id] >= config.target_network_update_freq
            host = {key: _numpy(module_batch[key]) for key in _JAX_BATCH_KEYS}
            out = update(host, target_update=due)
            stats = tuple(torch.from_numpy(out[name]) for name in _JAX_STATS)
            self._record_loss_stats(module_id, stats)
            losses[module_id] = stats[0] + stats[1] + stats[2] + stats[3]
        return {}, losses, {}

    def build_jax_update(self, module_id: ModuleID) -> JaxSACUpdate:
        """A :class:`JaxSACUpdate` of this learner's module ``module_id`` (its networks, optimizers, temperature and
        SAC settings), not registered: what the learner builds at the module's first JAX update."""
        module = self._module[module_id].unwrapped()
        if not isinstance(module, MoEGuideSACTorchRLModule) or not isinstance(module.action_space, gym.spaces.Box):
            raise ValueError(
                f"fast_path(update='jax'): module {module_id!r} is {type(module).__name__} on "
                f"{module.action_space}; the JAX update ports this package's SAC module on a Box action space "
                "(use fast_path(update='torch'))"
            )
        config = self.config.get_config_for_module(module_id)
        return JaxSACUpdate(
            module,
            self._sac_optimizers(module_id, module),
            self.curr_log_alpha[module_id],
            gamma=config.gamma,
            tau=config.tau,
            target_entropy=float(self.target_entropy[module_id]),
            seed=self.config.seed if self.config.seed is not None else 0,
        )

    def _jax_update_for(self, module_id: ModuleID) -> JaxSACUpdate:
        update = self.jax_updates.get(module_id)
        if update is None:
            update = self.build_jax_update(module_id)
            key = self._pending_jax_keys.pop(module_id, None)  # restored before the first update
            if key is not None:
                update.set_key(key)
            self.jax_updates[module_id] = update
            import jax

            logger.info(
                "fast path: module %r updates as one XLA program (fast_path(update='jax'), JAX %s on %s)",
                module_id,
                jax.__version__,
                jax.default_backend(),
            )
        return update

    def _sac_optimizers(self, module_id: ModuleID, module) -> dict:
        """``{"pi", "qf", "qf_twin", "log_alpha"}`` -> the torch optimizer that owns those parameters."""
        owners = {}
        for _, optimizer in self.get_optimizers_for_module(module_id):
            for group in optimizer.param_groups:
                for p in group["params"]:
                    owners[id(p)] = optimizer
        firsts = {
            "pi": module._pi_plan[0],
            "qf": module._q_plans["qf"][0],
            "qf_twin": module._q_plans["qf_twin"][0],
        }
        out = {}
        for name, step in firsts.items():
            layer = step.layer if isinstance(step, LinearReLU) else step
            out[name] = owners.get(id(layer.weight))
        out["log_alpha"] = owners.get(id(self.curr_log_alpha[module_id]))
        missing = [name for name, optimizer in out.items() if optimizer is None]
        if missing:
            raise ValueError(f"fast_path(update='jax'): no optimizer of module {module_id!r} holds the {missing} "
                             "parameters (RLlib's SAC optimizers were expected)")  # fmt: skip
        return out

    def sync_jax_to_torch(self) -> None:
        """Write every JAX update's state into the torch module and optimizers (a no-op when they are current)."""
        for update in self.jax_updates.values():
            update.to_torch()

    def _save_jax_keys(self, state: dict) -> None:
        """The JAX updates' random keys into a Learner ``state``, so a restored run draws on from where it was."""
        if self.jax_updates:
            state[JAX_KEY_STATE] = {mid: update.get_key() for mid, update in self.jax_updates.items()}

    def _restore_jax_updates(self, state: dict) -> None:
        """After torch took ``state``: the JAX updates read networks, temperature and moments from torch again at
        their next update; their random key is the state's (a state without one, e.g. the torch update's: the
        seed's, as in a new run). Keys of updates not built yet wait for their first update."""
        keys = state.get(JAX_KEY_STATE, {})
        for module_id, update in self.jax_updates.items():
            update.state = None
            update.torch_behind = False
            update.reset_key(keys.get(module_id))
        self._pending_jax_keys = {mid: key for mid, key in keys.items() if mid not in self.jax_updates}
