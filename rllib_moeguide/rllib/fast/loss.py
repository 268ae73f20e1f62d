"""SAC's twin-Q loss for continuous actions, as one pure function of the forward pass's tensors.

The terms of RLlib 2.61's ``SACTorchLearner._compute_loss_for_module_continuous`` (twin Q),
in the same order, so that a loss computed here equals RLlib's to the last bit:

* the soft Bellman target (Haarnoja et al. 2018, eq. 3) with no bootstrap past
  termination, ``r + gamma^n (1 - terminated) (min target Q(s', a') - alpha log pi(a'|s'))``,
  detached;
* the twin-averaged TD error ``(|Q1 - y| + |Q2 - y|) / 2`` (the replay priorities);
* both critics' Huber losses (delta 1) weighted by the importance weights;
* the actor loss ``mean(alpha log pi(a|s) - min Q(s, a))`` and the temperature loss
  ``-mean(log_alpha (log pi(a|s) + target_entropy))``, with ``alpha`` and ``log pi``
  detached where RLlib detaches them.

Both learners' paths call it: the eager fast learner with its module's forward outputs
(:meth:`~rllib_moeguide.rllib.fast.learner.MoEGuideSACTorchLearner._twin_q_continuous_loss`)
and the compiled update inside its traced function (:func:`~rllib_moeguide.rllib.fast.compiled.make_sac_loss`).
"""

from __future__ import annotations

import torch
import torch.nn.functional as F

__all__ = ["twin_q_loss"]


def twin_q_loss(
    *,
    log_alpha: torch.Tensor,
    q_selected: torch.Tensor,
    q_twin_selected: torch.Tensor,
    logp: torch.Tensor,
    q_curr: torch.Tensor,
    q_target_next: torch.Tensor,
    logp_next: torch.Tensor,
    rewards: torch.Tensor,
    terminateds: torch.Tensor,
    n_step: torch.Tensor,
    weights: torch.Tensor,
    gamma: float,
    target_entropy,
) -> tuple[torch.Tensor, tuple, tuple]:
    """SAC's total twin-Q loss and its parts.

    Args:
        log_alpha: The learned temperature's log, shape ``(1,)``.
        q_selected, q_twin_selected: Both critics at the batch's (obs, action), ``(B,)``.
        logp: log pi(a~|s) of the resampled current actions, ``(B,)``.
        q_curr: min of both critics at (obs, resampled action), critics' weights frozen, ``(B,)``.
        q_target_next: min of both target critics at (next obs, next action), ``(B,)``.
        logp_next: log pi(a'|s') of the next actions, ``(B,)``.
        rewards, terminateds, n_step, weights: The batch's columns, ``(B,)``.
        gamma: The discount; target_entropy: SAC's entropy target.

    Returns:
        ``(total_loss, losses, stats)``: ``losses = (actor_loss, critic_loss, critic_twin_loss,
        alpha_loss)`` with their graphs (RLlib's per-optimizer backward passes need them), and
        ``stats = (actor_loss, critic_loss, critic_twin_loss, alpha_loss, alpha, logp, q_curr,
        td_error)``, all detached.
    """
    alpha = torch.exp(log_alpha)
    alpha_detached = alpha.detach()
    q_target_next = q_target_next - alpha_detached * logp_next
    q_next_masked = (1.0 - terminateds.float()) * q_target_next
    q_selected_target = (rewards + (gamma**n_step) * q_next_masked).detach()
    td_error = (torch.abs(q_selected - q_selected_target) + torch.abs(q_twin_selected - q_selected_target)) * 0.5
    critic_loss = torch.mean(weights * F.huber_loss(q_selected, q_selected_target, reduction="none", delta=1.0))
    critic_twin_loss = torch.mean(
        weights * F.huber_loss(q_twin_selected, q_selected_target, reduction="none", delta=1.0)
    )
    actor_loss = torch.mean(alpha_detached * logp - q_curr)
    alpha_loss = -torch.mean(log_alpha * (logp.detach() + target_entropy))
    total_loss = actor_loss + critic_loss + alpha_loss
    total_loss = total_loss + critic_twin_loss
    stats = (
        actor_loss.detach(),
        critic_loss.detach(),
        critic_twin_loss.detach(),
        alpha_loss.detach(),
        alpha_detached,
        logp.detach(),
        q_curr.detach(),
        td_error.detach(),
    )
    return total_loss, (actor_loss, critic_loss, critic_twin_loss, alpha_loss), stats
