"""RLlib's SAC RLModule: the same networks and maths with less per-call overhead.

Two changes, both leaving every output unchanged (``tests/rllib/test_fast_path.py``
compares updates with RLlib's own module and learner):

**Plain MLP forward passes.** RLlib runs each network as encoder -> head, every level
an ``nn.Module`` call with dict inputs and outputs (~60 module calls per SAC update).
When all networks are RLlib's plain MLPs (linear layers and elementwise activations, the
default and :class:`~rllib_moeguide.rllib.fast.catalog.PaperSACCatalog` alike),
:class:`MoEGuideSACTorchRLModule` runs them as one flat sequence of ``F.linear`` and
activation calls on the same parameters, and the parts of SAC's training forward pass
that never receive gradients (policy logits at the next observations, the target
critics) under ``torch.no_grad()``. The actor's ``q_curr`` goes through the critics with
detached weights instead of switching ``requires_grad`` off and on for every critic
parameter (the same gradient: to the actions, not to the critics). Random draws happen
in RLlib's order. Any other network (LayerNorm, CNN, LSTM, discrete actions, one Q net)
takes RLlib's own forward pass.

**Constant-time ``train()`` / ``eval()`` when the mode does not change.
RLlib's ``TorchRLModule`` calls ``self.train()`` at every ``forward_train`` (every
update) and ``self.eval()`` at every ``forward_exploration`` (every env step). torch's
``Module.train`` walks all ~80 submodules and sets an attribute on each, ~0.6 ms per
call here -- on a module that is almost always in that mode already (the Learner's copy
only trains, the EnvRunner's copy only acts). :class:`MoEGuideSACTorchRLModule` skips
the walk when the whole module was last set to the requested mode by itself; any other
change goes through torch's ``train`` as before. The inference-only copy (EnvRunners)
rests in eval mode, so that ``forward_exploration``'s ``eval()`` ... ``train()`` pair does
not toggle it twice per env step. No layer of SAC's networks behaves differently in the
two modes (no dropout, no batch norm), so the outputs are the same.

Caveat: a mode set directly on a *submodule* (``module.pi.eval()``) is not seen; set it on
the RLModule (``module.eval()``) instead, as RLlib itself does.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any, NamedTuple

import gymnasium as gym
import torch
import torch.nn.functional as F
from ray.rllib.algorithms.sac.sac_learner import ACTION_DIST_INPUTS_NEXT, QF_PREDS, QF_TWIN_PREDS
from ray.rllib.algorithms.sac.torch.default_sac_torch_rl_module import DefaultSACTorchRLModule
from ray.rllib.core.columns import Columns
from ray.rllib.core.models.torch.encoder import TorchMLPEncoder
from ray.rllib.core.models.torch.heads import TorchMLPHead
from ray.rllib.core.models.torch.primitives import TorchMLP
from torch import nn

from rllib_moeguide.rllib.fast.catalog import ConcatObsActionEncoder
from rllib_moeguide.rllib.fast.gemm import OneDNNLinear, onednn_linear, onednn_linear_relu, use_onednn

__all__ = ["MoEGuideSACTorchRLModule", "LinearReLU", "run_plan"]

#: Elementwise activation modules run as plain functions (same results).
_ACTIVATIONS: dict[type, Callable] = {
    nn.ReLU: torch.relu,
    nn.Tanh: torch.tanh,
    nn.Sigmoid: torch.sigmoid,
    nn.SiLU: F.silu,
    nn.ELU: F.elu,
}

#: One network as a flat sequence: linear layers (run as F.linear on their own parameters, or oneDNN's linear for a
#: :class:`~rllib_moeguide.rllib.fast.gemm.OneDNNLinear`) and activations.
_Plan = list  # of nn.Linear, LinearReLU and activation functions
_LINEARS = (nn.Linear, OneDNNLinear)


class LinearReLU(NamedTuple):
    """A plan step: a :class:`~rllib_moeguide.rllib.fast.gemm.OneDNNLinear` and the ReLU after it, run as one oneDNN
    call with ReLU as the product's post-op (the same outputs and gradients up to rounding)."""

    layer: OneDNNLinear


def _plan(encoder: nn.Module, head: nn.Module, encoder_type: type) -> _Plan | None:
    """``encoder -> head`` as a flat layer sequence, or None if either is not a plain RLlib MLP.

    The head's log-std clipping (RLlib's diagonal-Gaussian policy head) is not part of
    the plan: :meth:`MoEGuideSACTorchRLModule.policy_logits` applies it.
    """
    if type(encoder) is not encoder_type or type(head) is not TorchMLPHead:
        return None
    steps: _Plan = []
    for model in (encoder, head):
        net = getattr(model, "net", None)
        if type(net) is not TorchMLP:
            return None
        for layer in net.mlp:
            if type(layer) in _LINEARS:
                steps.append(layer)
            elif type(layer) in _ACTIVATIONS:
                steps.append(_ACTIVATIONS[type(layer)])
            else:  # LayerNorm, dropout, ...: RLlib's forward
                return None
    fused: _Plan = []
    for step in steps:
        if step is torch.relu and fused and type(fused[-1]) is OneDNNLinear:
            fused[-1] = LinearReLU(fused[-1])
        else:
            fused.append(step)
    return fused


def run_plan(plan: _Plan, x: torch.Tensor, detach_weights: bool = False) -> torch.Tensor:
    for step in plan:
        kind = type(step)
        if kind is LinearReLU:
            layer, linear = step.layer, onednn_linear_relu
        elif kind in _LINEARS:
            layer, linear = step, onednn_linear if kind is OneDNNLinear else F.linear
        else:
            x = step(x)
            continue
        weight, bias = layer.weight, layer.bias
        if detach_weights:
            weight, bias = weight.detach(), None if bias is None else bias.detach()
        x = linear(x, weight, bias)
    return x


class MoEGuideSACTorchRLModule(DefaultSACTorchRLModule):
    """``DefaultSACTorchRLModule`` whose ``train(mode)`` returns at once if the module is in ``mode``."""

    def setup(self) -> None:
        super().setup()
        self._build_plans()
        if self.inference_only:
            # The EnvRunner's copy only acts: at rest in eval mode, forward_exploration's
            # eval()/train() pair becomes two no-ops instead of two walks per env step.
            self.eval()

    def train(self, mode: bool = True):
        if self.__dict__.get("_moe_guide_mode") is mode and self.training is mode:
            return self
        super().train(mode)
        self.__dict__["_moe_guide_mode"] = mode
        return self

    # ------------------------------------------------------------------ forward passes
    def _build_plans(self) -> None:
        """Flat layer sequences of the policy and (learner copy) the four critics, where RLlib's nets are plain MLPs."""
        self._pi_plan: _Plan | None = None
        self._pi_log_std_clip: float | None = None
        self._q_plans: dict[str, _Plan] | None = None
        if not isinstance(self.action_space, gym.spaces.Box):
            return
        self._pi_plan = _plan(self.pi_encoder, self.pi, TorchMLPEncoder)
        if self._pi_plan is not None and self.pi.clip_log_std:
            self._pi_log_std_clip = float(self.pi.log_std_clip_param_const)
        if self.inference_only or not self.twin_q or self._pi_plan is None:
            return
        names = {
            "qf": ("qf_encoder", "qf"),
            "qf_twin": ("qf_twin_encoder", "qf_twin"),
            "target_qf": ("target_qf_encoder", "target_qf"),
            "target_qf_twin": ("target_qf_twin_encoder", "target_qf_twin"),
        }
        plans = {}
        for key, (encoder, head) in names.items():
            if not (hasattr(self, encoder) and hasattr(self, head)):
                return  # target nets are made in make_target_networks(): planned then
            plans[key] = _plan(getattr(self, encoder), getattr(self, head), ConcatObsActionEncoder)
            if plans[key] is None or getattr(self, head).clip_log_std:
                return
        self._q_plans = plans

    def make_target_networks(self) -> None:
        super().make_target_networks()
        self._build_plans()

    def use_onednn_gemms(self) -> int:
        """Run this module's large enough linear layers' GEMMs with oneDNN (:mod:`rllib_moeguide.rllib.fast.gemm`;
        the same parameters and ``state_dict``) and re-plan the flat forward passes; returns how many layers."""
        converted = use_onednn(self)
        self._build_plans()
        return converted

    def policy_logits(self, obs: torch.Tensor) -> torch.Tensor:
        """The actor's distribution inputs (mean, clipped log-std) at ``obs: (batch, obs_dim)`` (flat plan;
        needs ``_pi_plan``)."""
        logits = run_plan(self._pi_plan, obs)
        if self._pi_log_std_clip is not None:
            mean, log_std = torch.chunk(logits, 2, dim=-1)
            logits = torch.cat((mean, torch.clamp(log_std, -self._pi_log_std_clip, self._pi_log_std_clip)), dim=-1)
        return logits

    def _forward_inference(self, batch: dict) -> dict[str, Any]:
        if self._pi_plan is None or not isinstance(batch.get(Columns.OBS), torch.Tensor):
            return super()._forward_inference(batch)
        # Without autograd, as TorchRLModule's default (RLlib's SAC module and its EnvRunner
        # record a graph at every env step that nothing back-propagates).
        with torch.no_grad():
            return {Columns.ACTION_DIST_INPUTS: self.policy_logits(batch[Columns.OBS])}

    def _forward_train_continuous(self, batch: dict[str, Any]) -> dict[str, Any]:
        plans = self._q_plans
        if plans is None:
            return super()._forward_train_continuous(batch)
        obs, next_obs = batch[Columns.OBS], batch[Columns.NEXT_OBS]
        output: dict[str, Any] = {}
        # Critics on the stored actions (the critic loss's predictions).
        obs_actions = torch.cat([obs, batch[Columns.ACTIONS]], dim=-1)
        output[QF_PREDS] = run_plan(plans["qf"], obs_actions).squeeze(-1)
        output[QF_TWIN_PREDS] = run_plan(plans["qf_twin"], obs_actions).squeeze(-1)
        # Policy at the current (gradients) and next observations (none: only targets use it).
        logits = self.policy_logits(obs)
        with torch.no_grad():
            logits_next = self.policy_logits(next_obs)
        output[Columns.ACTION_DIST_INPUTS] = logits
        output[ACTION_DIST_INPUTS_NEXT] = logits_next
        dist_cls = self.get_train_action_dist_cls()
        # Random draws in RLlib's order: reparameterised current actions, then next actions.
        actions_resampled, output["logp_resampled"] = dist_cls.from_logits(logits).rsample_and_logp()
        with torch.no_grad():
            actions_next, logp_next = dist_cls.from_logits(logits_next).sample_and_logp()
            output["logp_next_resampled"] = logp_next
            next_obs_actions = torch.cat([next_obs, actions_next], dim=-1)
            output["q_target_next"] = torch.min(
                run_plan(plans["target_qf"], next_obs_actions), run_plan(plans["target_qf_twin"], next_obs_actions)
            ).squeeze(-1)
        # The actor's Q: gradients to the actions (hence the policy), none to the critics.
        obs_pi = torch.cat([obs, actions_resampled], dim=-1)
        output["q_curr"] = torch.min(
            run_plan(plans["qf"], obs_pi, detach_weights=True), run_plan(plans["qf_twin"], obs_pi, detach_weights=True)
        ).squeeze(-1)
        return output
