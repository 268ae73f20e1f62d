"""RLlib's SAC torch learner with the same maths and fewer per-update costs.

:class:`MoEGuideSACTorchLearner` is :class:`SACTorchLearner` (Huber critic loss, twin Q,
automatic entropy, Polyak target update) with eight of its per-update costs removed;
each change leaves every parameter update unchanged (up to rounding) (``TestLearner`` in
``tests/rllib/test_fast_path.py``
compares it with the stock learner, update by update):

* **one backward pass instead of four.** The stock learner back-propagates the actor,
  critic, twin-critic and alpha losses one at a time (``retain_graph=True``). Their
  parameter sets are disjoint -- the module freezes the Q nets while computing the
  actor's ``q_curr``, and the critic targets, ``alpha`` in the actor loss and the log
  probabilities in the alpha loss are all detached -- so the gradient of their sum is
  each loss's own gradient on its own parameters.
* **one finiteness check per update instead of one per parameter tensor and
  optimizer** (``torch.isfinite(grad).all()`` ~38 times, each a device sync on the
  result). ``torch._foreach_norm`` over all gradients is NaN/inf exactly when some
  gradient is; only then does the stock per-tensor handling run (with its warnings,
  and the ``torch_skip_nan_gradients`` semantics).
* **Adam's fused kernel** (``fused=True``) instead of torch's per-tensor loop on CPU --
  the same update rule, equal up to floating-point rounding.
* **the soft target update as one fused ``torch._foreach_lerp_``** instead of a
  ``state_dict`` comprehension and ``load_state_dict`` per target net:
  ``target <- target + tau * (main - target)`` is ``tau * main + (1 - tau) * target``.

* **loss stats logged once per metrics reduce** (``defer_loss_stats``, set by the fast
  replay path for a local Learner): RLlib logs eleven stats with window 1 on every
  update, so only the last update's values are ever reported; they are kept as tensors
  and logged before the reduce. The loss itself (twin-Q, continuous actions) is RLlib's,
  term by term; other cases call RLlib's.

* **freed memory kept for reuse** (``fast_path(keep_freed_memory=True)``, the default; also applied by the
  algorithm's own process): glibc hands each update's ~256 KB activations back to the OS and faults them in again
  (~650-1,100 minor page faults per update at Hopper's sizes); with its thresholds raised the update reuses them.

* **oneDNN's GEMMs where torch's MKL runs a generic path** (``fast_path(gemm="auto")``, the default: on a non-Intel
  CPU with AVX-512 MKL multiplies AVX2-wide; oneDNN, in the same wheel, uses AVX-512): the networks' linear layers
  multiply with oneDNN, forward and backward, in the eager and the compiled update
  (:mod:`rllib_moeguide.rllib.fast.gemm`); equal up to rounding.

* **one ready batch updates without RLlib's iterator machinery** (:meth:`MoEGuideSACTorchLearner.update`,
  the fast path's case): the same steps as ``Learner.update`` in the same order, ~0.2-0.3 ms
  less per update; anything else goes to RLlib's ``update``.

It also checkpoints the learned temperature ``log_alpha``, which RLlib 2.61's
``SACLearner.get_state`` leaves out (a restored stock learner starts again at alpha = 1).

The default learner of :class:`~rllib_moeguide.rllib.sac.MoEGuideConfig` for torch;
``config.fast_path(learner="rllib")`` selects the stock one.
"""

from __future__ import annotations

import logging
from typing import Any

import gymnasium as gym
import torch
from ray.rllib.algorithms.dqn.dqn_learner import LAST_TARGET_UPDATE_TS, NUM_TARGET_UPDATES, DQNLearner
from ray.rllib.algorithms.sac.sac_learner import (
    LOGPS_KEY,
    QF_LOSS_KEY,
    QF_MAX_KEY,
    QF_MEAN_KEY,
    QF_MIN_KEY,
    QF_PREDS,
    QF_TWIN_LOSS_KEY,
    QF_TWIN_PREDS,
    TD_ERROR_MEAN_KEY,
)
from ray.rllib.algorithms.sac.torch.sac_torch_learner import SACTorchLearner
from ray.rllib.core.columns import Columns
from ray.rllib.core.learner.learner import POLICY_LOSS_KEY
from ray.rllib.core.learner.torch.torch_learner import TorchLearner
from ray.rllib.core.rl_module.apis import TargetNetworkAPI
from ray.rllib.policy.sample_batch import MultiAgentBatch
from ray.rllib.utils.annotations import override
from ray.rllib.utils.metrics import NUM_ENV_STEPS_SAMPLED_LIFETIME, TD_ERROR_KEY
from ray.rllib.utils.metrics.ray_metrics import TimerAndPrometheusLogger
from ray.rllib.utils.typing import ModuleID, ParamDict, TensorType

from rllib_moeguide.rllib.fast.compiled import CompiledSACLoss
from rllib_moeguide.rllib.fast.deferred_metrics import DeferredMetrics, MetricsRecorder
from rllib_moeguide.rllib.fast.gemm import resolve_gemm, use_onednn
from rllib_moeguide.rllib.fast.jax_learner import JAX_KEY_STATE, JaxUpdateMixin
from rllib_moeguide.rllib.fast.loss import twin_q_loss
from rllib_moeguide.rllib.fast.module import MoEGuideSACTorchRLModule
from rllib_moeguide.similarity.memory import keep_freed_memory

__all__ = ["MoEGuideSACTorchLearner", "LOG_ALPHA_STATE", "JAX_KEY_STATE"]

logger = logging.getLogger(__name__)

#: Learner state key of the learned SAC temperature (per module), see ``get_state``.
LOG_ALPHA_STATE = "moe_guide_log_alpha"


class MoEGuideSACTorchLearner(JaxUpdateMixin, SACTorchLearner):
    """SAC's torch learner: one backward pass, one finiteness check, fused Adam and target update."""

    #: TD errors |Q - target| (twin-averaged) of the last update, per module (a detached tensor).
    last_td_errors: dict[ModuleID, TensorType]

    #: Keep each update's loss stats as tensors and log only the last update's, before the
    #: metrics reduce (:meth:`log_deferred_loss_stats`); set by the fast replay path for a
    #: local Learner, whose metrics it reduces once per training iteration. Off: RLlib's
    #: logging on every update (remote Learners, RLlib's own training loop).
    defer_loss_stats: bool = False

    #: Update one ready batch without RLlib's iterator machinery (:meth:`update`); False: always RLlib's ``update``
    #: (a switch for benchmarks and tests; the results are the same).
    one_batch_update: bool = True

    @override(SACTorchLearner)
    def build(self) -> None:
        if getattr(self.config, "fast_keep_freed_memory", False):  # a remote Learner's own process
            keep_freed_memory()
        super().build()
        self._build_jax_updates()
        if not self._jax_enabled:  # the JAX update makes no torch products: nothing to convert
            self._use_gemm()
        else:
            self._use_jax_torch_threads()
        self.last_td_errors = {}
        self._loss_stats: dict[ModuleID, tuple] = {}
        self._deferred_metrics = DeferredMetrics()
        self._metrics_recorder = MetricsRecorder(self._deferred_metrics)

    def _use_gemm(self) -> None:
        """``fast_path(gemm=...)``: the update's GEMMs by oneDNN where that was chosen (see
        :mod:`rllib_moeguide.rllib.fast.gemm`; under ``compile=True`` as custom ops inductor keeps)."""
        if resolve_gemm(getattr(self.config, "fast_gemm", "blas")) != "onednn":
            return
        converted = 0
        for module in self.module._rl_modules.values():
            if isinstance(module, MoEGuideSACTorchRLModule):
                converted += module.use_onednn_gemms()
            elif isinstance(module, torch.nn.Module):
                converted += use_onednn(module)
        logger.info(
            "fast path: %d linear layers multiply with oneDNN (fast_path(gemm=%r))", converted, self.config.fast_gemm
        )

    @override(SACTorchLearner)
    def configure_optimizers_for_module(self, module_id: ModuleID, config=None) -> None:
        super().configure_optimizers_for_module(module_id, config)
        # Adam's fused CPU/GPU kernel: the same update rule in one kernel per optimizer
        # (torch's default on CPU is a Python loop over the tensors). Equal up to rounding.
        for _, optim in self.get_optimizers_for_module(module_id):
            if isinstance(optim, torch.optim.Adam):
                for group in optim.param_groups:
                    if all(
                        p.device.type in ("cpu", "cuda") and p.dtype in (torch.float32, torch.float64)
                        for p in group["params"]
                    ):
                        group["fused"], group["foreach"] = True, False

    @override(SACTorchLearner)
    def compute_loss_for_module(
        self, *, module_id: ModuleID, config, batch: dict[str, Any], fwd_out: dict[str, TensorType]
    ) -> TensorType:
        module = self._module[module_id]
        if isinstance(module.action_space, gym.spaces.Box) and config.twin_q:
            return self._twin_q_continuous_loss(module_id, config, batch, fwd_out)
        loss = super().compute_loss_for_module(module_id=module_id, config=config, batch=batch, fwd_out=fwd_out)
        # SAC logs the per-sample TD errors as an item series; keep the last batch's for the
        # flat replay path (and, when its metrics are deferred, drop them from the metrics,
        # which would accumulate them until the reduce).
        stats = self.metrics._get_key((module_id, TD_ERROR_KEY), key_error=False)
        if stats is not None and len(stats):
            item = stats.items[-1]
            self.last_td_errors[module_id] = item.detach() if torch.is_tensor(item) else item
            if self.defer_loss_stats:
                self.metrics.delete(module_id, TD_ERROR_KEY)
        return loss

    def _twin_q_continuous_loss(
        self, module_id: ModuleID, config, batch: dict[str, Any], fwd_out: dict[str, TensorType]
    ) -> TensorType:
        """``SACTorchLearner._compute_loss_for_module_continuous`` (twin Q), the same terms in the same order.

        Only the logging differs: the stats RLlib logs on every update (window 1, i.e. the
        last update's values are reported) are kept as tensors and logged once, before the
        metrics reduce, when ``defer_loss_stats`` is set (see :meth:`log_deferred_loss_stats`).
        """
        total_loss, losses, stats = twin_q_loss(
            log_alpha=self.curr_log_alpha[module_id],
            q_selected=fwd_out[QF_PREDS],
            q_twin_selected=fwd_out[QF_TWIN_PREDS],
            logp=fwd_out["logp_resampled"],
            q_curr=fwd_out["q_curr"],
            q_target_next=fwd_out["q_target_next"],
            logp_next=fwd_out["logp_next_resampled"],
            rewards=batch[Columns.REWARDS],
            terminateds=batch[Columns.TERMINATEDS],
            n_step=batch["n_step"],
            weights=batch["weights"],
            gamma=config.gamma,
            target_entropy=self.target_entropy[module_id],
        )
        actor_loss, critic_loss, critic_twin_loss, alpha_loss = (
            losses  # RLlib's per-optimizer backward passes (mixed precision)
        )
        self._temp_losses[(module_id, POLICY_LOSS_KEY)] = actor_loss
        self._temp_losses[(module_id, QF_LOSS_KEY)] = critic_loss
        self._temp_losses[(module_id, "alpha_loss")] = alpha_loss
        self._temp_losses[(module_id, QF_TWIN_LOSS_KEY)] = critic_twin_loss
        self._record_loss_stats(module_id, stats)
        return total_loss

    def _record_loss_stats(self, module_id: ModuleID, stats: tuple) -> None:
        """Keep an update's TD errors (priorities) and loss stats; log them now unless deferred."""
        td_error = stats[-1]
        self.last_td_errors[module_id] = td_error
        self._loss_stats[module_id] = stats
        if not self.defer_loss_stats:
            # Priorities come from the reduced results: RLlib's item series of TD errors.
            self.metrics.log_value(key=(module_id, TD_ERROR_KEY), value=td_error, reduce="item_series")
            self.log_deferred_loss_stats()

    # ------------------------------------------------------------------ one ready batch
    @override(SACTorchLearner)
    def update(self, batch=None, *, timesteps=None, _no_metrics_reduce: bool = False, **kwargs):
        """``Learner.update`` for one ready ``MultiAgentBatch`` of a single Learner: the same steps, without the
        iterator.

        For that case RLlib's ``update`` wraps the batch in a ``TrainingData`` (validated, refs resolved), scans
        every column twice for numpy arrays, negotiates an update plan (for Learner groups), builds a one-item
        minibatch iterator and toggles slicing flags that stateless modules do not use: ~0.4 ms per update here.
        This does what remains, in RLlib's order -- tensors from the batch (``_convert_batch_type``),
        ``_weights_seq_no``, ``before_gradient_based_update``, ``_update`` (timed for Ray's metrics), the Prometheus
        and steps-trained metrics, each module's total loss (window 1), ``after_gradient_based_update``, the reduce
        unless ``_no_metrics_reduce`` -- so weights, optimizer state and metrics come out the same. With
        ``defer_loss_stats`` the steps-trained metrics and total loss are kept
        (:class:`~rllib_moeguide.rllib.fast.deferred_metrics.DeferredMetrics`) and logged by
        :meth:`log_deferred_loss_stats`, before the fast path's reduce. Anything else (episodes, several batches,
        epochs or minibatches, Learner groups, ``policies_to_train``, modules missing or empty, sequences) goes to
        RLlib's.
        """
        if kwargs or not self.one_batch_update or not self._is_one_ready_batch(batch):
            return super().update(batch=batch, timesteps=timesteps, _no_metrics_reduce=_no_metrics_reduce, **kwargs)
        self._check_is_built()
        tensor_batch = self._convert_batch_type(batch)
        self._weights_seq_no += 1
        timesteps = timesteps or {}
        self.before_gradient_based_update(timesteps=timesteps)
        with TimerAndPrometheusLogger(self._metrics_learner_inner_update):
            _, loss_per_module, _ = self._update(tensor_batch.policy_batches)
        self._log_metrics(batch=tensor_batch)
        if self.defer_loss_stats:  # the fast path reduces once per iteration: RLlib's logging, kept until then
            metrics, self.metrics = self.metrics, self._metrics_recorder
            try:
                self._log_steps_trained_metrics(tensor_batch)
                for module_id, loss in loss_per_module.items():
                    self.metrics.log_value(key=(module_id, self.TOTAL_LOSS_KEY), value=loss, window=1)
            finally:
                self.metrics = metrics
        else:
            self._log_steps_trained_metrics(tensor_batch)
            for module_id, loss in loss_per_module.items():
                self.metrics.log_value(key=(module_id, self.TOTAL_LOSS_KEY), value=loss, window=1)
        self.after_gradient_based_update(timesteps=timesteps)
        if not _no_metrics_reduce:
            return self.metrics.reduce()
        return None

    def _is_one_ready_batch(self, batch) -> bool:
        if not isinstance(batch, MultiAgentBatch) or not batch.policy_batches:
            return False
        config = self.config
        if (
            config.num_learners > 1
            or config.policies_to_train is not None
            or getattr(config, "never_skip_update", False)
        ):
            return False
        for module_id, module_batch in batch.policy_batches.items():
            if module_id not in self.module or not len(module_batch) or self.module[module_id].is_stateful():
                return False
            if Columns.SEQ_LENS in module_batch:
                return False
        return True

    # ------------------------------------------------------------------ compiled update
    @override(SACTorchLearner)
    def _uncompiled_update(self, batch: dict, **kwargs):
        """RLlib's update, or with ``fast_path(compile=True)`` forward pass and loss as one compiled function, or
        with ``fast_path(update="jax")`` the whole update as one XLA program.

        The compiled path (:mod:`rllib_moeguide.rllib.fast.compiled`) covers what the eager
        fast path computes itself -- twin Q, continuous actions, plain MLP networks, no mixed
        precision; anything else runs the eager update. The JAX update
        (:mod:`rllib_moeguide.rllib.fast.jax_update`) covers the same modules and refuses others when it is built.
        """
        if self._jax_enabled:
            return self._jax_update(batch)
        losses = self._compiled_losses(batch) if getattr(self.config, "fast_compile", False) else None
        if losses is None:
            return super()._uncompiled_update(batch, **kwargs)
        self._compute_off_policyness(batch)
        gradients = self.compute_gradients(losses)
        self.apply_gradients(self.postprocess_gradients(gradients))
        return {}, losses, {}

    # ------------------------------------------------------------------ the JAX update (JaxUpdateMixin)
    @override(SACTorchLearner)
    def before_gradient_based_update(self, *, timesteps: dict[str, Any]) -> None:
        super().before_gradient_based_update(timesteps=timesteps)
        self._jax_timestep = timesteps.get(NUM_ENV_STEPS_SAMPLED_LIFETIME, 0)  # is a target update due (JAX)?

    def _compiled_losses(self, batch: dict) -> dict[ModuleID, TensorType] | None:
        """Each module's total loss from its compiled SAC loss (None if some module can't take it)."""
        if self._grad_scalers is not None:
            return None
        functions = {}
        for module_id in batch:
            function = self._compiled_loss_for(module_id)
            if function is None:
                return None
            functions[module_id] = function
        losses = {}
        for module_id, function in functions.items():
            b = batch[module_id]
            obs = b[Columns.OBS]
            # The update's two standard-normal draws, eagerly and in RLlib's order (current
            # actions, then next actions): the same generator calls as the eager update.
            shape = (obs.shape[0], b[Columns.ACTIONS].shape[-1])
            eps = torch.empty(shape, dtype=obs.dtype, device=obs.device).normal_()
            eps_next = torch.empty(shape, dtype=obs.dtype, device=obs.device).normal_()
            total, stats = function(
                self.curr_log_alpha[module_id],
                obs,
                b[Columns.ACTIONS],
                b[Columns.REWARDS],
                b[Columns.NEXT_OBS],
                b[Columns.TERMINATEDS],
                b["weights"],
                b["n_step"],
                eps,
                eps_next,
            )
            self._record_loss_stats(module_id, stats)
            losses[module_id] = total
        return losses

    def _compiled_loss_for(self, module_id: ModuleID) -> CompiledSACLoss | None:
        cache = self.__dict__.setdefault("_moe_guide_compiled", {})
        module = self._module[module_id].unwrapped()
        key = (module_id, id(module))
        if key not in cache:
            config = self.config.get_config_for_module(module_id)
            planned = (
                isinstance(module.action_space, gym.spaces.Box)
                and config.twin_q
                and getattr(module, "_pi_plan", None) is not None
                and getattr(module, "_q_plans", None) is not None
            )
            cache[key] = (
                CompiledSACLoss(
                    module,
                    gamma=config.gamma,
                    target_entropy=float(self.target_entropy[module_id]),
                    cache_dir=getattr(self.config, "fast_compile_cache_dir", None),
                )
                if planned
                else None
            )
        return cache[key]

    def log_deferred_loss_stats(self) -> None:
        """Log the last update's loss stats, as RLlib's SAC learner does after every update (and the kept
        steps-trained metrics)."""
        if self._deferred_metrics:
            self._deferred_metrics.flush_into(self.metrics)
        for module_id, stats in self._loss_stats.items():
            actor_loss, critic_loss, critic_twin_loss, alpha_loss, alpha, logp, q_curr, td_error = stats
            self.metrics.log_dict(
                {
                    POLICY_LOSS_KEY: actor_loss,
                    QF_LOSS_KEY: critic_loss,
                    "alpha_loss": alpha_loss,
                    "alpha_value": alpha[0],
                    "log_alpha_value": torch.log(alpha)[0],
                    "target_entropy": self.target_entropy[module_id],
                    LOGPS_KEY: torch.mean(logp),
                    QF_MEAN_KEY: torch.mean(q_curr),
                    QF_MAX_KEY: torch.max(q_curr),
                    QF_MIN_KEY: torch.min(q_curr),
                    TD_ERROR_MEAN_KEY: torch.mean(td_error),
                },
                key=module_id,
                window=1,
            )
            self.metrics.log_value(key=(module_id, QF_TWIN_LOSS_KEY), value=critic_twin_loss, window=1)
        self._loss_stats.clear()

    @override(SACTorchLearner)
    def compute_gradients(self, loss_per_module: dict[ModuleID, TensorType], **kwargs) -> ParamDict:
        if self._grad_scalers is not None:  # mixed precision: keep RLlib's handling
            return super().compute_gradients(loss_per_module, **kwargs)
        # The per-optimizer losses are not needed: the total's gradient is the same.
        self._temp_losses.clear()
        return TorchLearner.compute_gradients(self, loss_per_module, **kwargs)

    @override(SACTorchLearner)
    def apply_gradients(self, gradients_dict: ParamDict) -> None:
        grads = [g for g in gradients_dict.values() if g is not None]
        if self._grad_scalers is not None or self._lr_scheduler_classes is not None or not grads:
            return super().apply_gradients(gradients_dict)
        finite = bool(torch.isfinite(torch.stack(torch._foreach_norm(grads))).all())
        if not finite:  # rare: RLlib's own per-tensor handling, warnings and all
            return super().apply_gradients(gradients_dict)
        for pid, grad in gradients_dict.items():
            self._params[pid].grad = grad
        for module_id, optimizer_names in self._module_optimizers.items():
            for optimizer_name in optimizer_names:
                self.get_optimizer(module_id, optimizer_name).step()

    @override(SACTorchLearner)
    def after_gradient_based_update(self, *, timesteps: dict[str, Any]) -> None:
        # What DQNLearner.after_gradient_based_update does, with the fused Polyak step.
        super(DQNLearner, self).after_gradient_based_update(timesteps=timesteps)
        timestep = timesteps.get(NUM_ENV_STEPS_SAMPLED_LIFETIME, 0)
        for module_id, module in self.module._rl_modules.items():
            config = self.config.get_config_for_module(module_id)
            if timestep - self.last_update_ts_by_mid[module_id] < config.target_network_update_freq:
                continue
            if not isinstance(module.unwrapped(), TargetNetworkAPI):
                continue
            if module_id not in self.jax_updates:  # the JAX update made its Polyak step itself
                targets, mains = self._target_pairs(module_id, module)
                with torch.no_grad():
                    torch._foreach_lerp_(targets, mains, config.tau)
            self.metrics.log_value((module_id, NUM_TARGET_UPDATES), 1, reduce="lifetime_sum")
            self.last_update_ts_by_mid[module_id] = timestep
            self.metrics.log_value((module_id, LAST_TARGET_UPDATE_TS), timestep, reduce="max")

    # ------------------------------------------------------------------ state
    @override(SACTorchLearner)
    def get_state(self, components=None, *, not_components=None, **kwargs):
        self.sync_jax_to_torch()  # the torch module and optimizers are the state's truth
        state = super().get_state(components, not_components=not_components, **kwargs)
        # RLlib 2.61's SAC learner leaves the learned temperature out of its state: a restored
        # learner starts again from alpha = 1 (log_alpha = 0). Keep it.
        state[LOG_ALPHA_STATE] = {mid: float(value.detach().cpu()[0]) for mid, value in self.curr_log_alpha.items()}
        self._save_jax_keys(state)
        return state

    @override(SACTorchLearner)
    def set_state(self, state) -> None:
        super().set_state(state)
        with torch.no_grad():
            for module_id, value in state.get(LOG_ALPHA_STATE, {}).items():
                self.curr_log_alpha[module_id].fill_(value)
        self._restore_jax_updates(state)

    def _target_pairs(self, module_id: ModuleID, module) -> tuple[list, list]:
        """(target tensors, main tensors) of every target pair, parameters and buffers alike."""
        cache = self.__dict__.setdefault("_moe_guide_target_pairs", {})
        key = (module_id, id(module))
        if key not in cache:
            targets, mains = [], []
            for main_net, target_net in module.unwrapped().get_target_network_pairs():
                main_state = main_net.state_dict(keep_vars=True)
                for name, target in target_net.state_dict(keep_vars=True).items():
                    if not torch.is_floating_point(target):
                        continue
                    targets.append(target.data)
                    mains.append(main_state[name].data)
            cache[key] = (targets, mains)
        return cache[key]
