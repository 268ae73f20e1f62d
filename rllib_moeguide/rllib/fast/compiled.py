"""SAC's twin-Q loss as one function of tensors, run compiled (``fast_path(compile=True)``).

The fast learner's eager update runs the module's forward pass
(:meth:`~rllib_moeguide.rllib.fast.module.MoEGuideSACTorchRLModule._forward_train_continuous`),
builds RLlib's ``TorchSquashedGaussian`` twice and then computes the loss
(:meth:`~rllib_moeguide.rllib.fast.learner.MoEGuideSACTorchLearner._twin_q_continuous_loss`):
~150 small torch calls per update, each paying Python and dispatcher overhead, and every
elementwise step its own pass over memory. :func:`make_sac_loss` writes the same forward
pass, distribution and loss as one function of the batch tensors, which ``torch.compile``
(inductor's C++ backend on CPU) turns into a few fused kernels -- forward and backward
(AOTAutograd compiles the backward graph with the forward).

The same maths, term for term:

* networks: the module's flat layer plans (``F.linear`` + activations on the module's own
  parameters), the actor's ``q_curr`` through the critics with detached weights, the next
  actions and target critics without gradients;
* the squashed Gaussian as RLlib's ``TorchSquashedGaussian``: ``log_std`` clamped to
  ``[MIN_LOG_NN_OUTPUT, MAX_LOG_NN_OUTPUT]``, ``u = loc + eps * scale``, torch's Normal log
  density of ``u`` minus the tanh Jacobian ``2 (log 2 - u - softplus(-2u))``, actions
  ``clamp(tanh(u), -1, 1)`` (normalised actions);
* the loss as the eager learner's: both call :func:`~rllib_moeguide.rllib.fast.loss.twin_q_loss`.

**Random draws.** Compiled code draws random numbers with its own generator (inductor's
Philox), not torch's CPU generator. So the two standard-normal draws of an update
(current actions, then next actions -- RLlib's order, the same calls on the same
generator as ``Normal.rsample`` and ``torch.normal``) happen *before* the compiled
function, in eager mode, and enter it as inputs: a compiled update consumes torch's
generator exactly as an eager one, and a seeded run draws the same actions either way.

``tests/rllib/test_compiled.py`` compares one update of the compiled learner with the
eager learner on the same batch and generator state (losses, TD errors, updated weights).
"""

from __future__ import annotations

import math
import os
import time
import warnings
from collections.abc import Callable

import torch
import torch.nn.functional as F
from ray.rllib.utils.numpy import MAX_LOG_NN_OUTPUT, MIN_LOG_NN_OUTPUT

from rllib_moeguide.rllib.fast.loss import twin_q_loss
from rllib_moeguide.rllib.fast.module import run_plan

__all__ = ["make_sac_loss", "CompiledSACLoss", "COMPILE_CACHE_ENV"]

#: torch's inductor reads its on-disk cache directory from this variable (compiled kernels and
#: FX graphs are reused from there by the next process that compiles the same graph).
COMPILE_CACHE_ENV = "TORCHINDUCTOR_CACHE_DIR"

_LOG_SQRT_2PI = math.log(math.sqrt(2 * math.pi))
_LOG_2 = math.log(2.0)


def _squashed_gaussian(logits: torch.Tensor, eps: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
    """(action, log-prob) of ``TorchSquashedGaussian.from_logits(logits)`` for the standard-normal draw ``eps``."""
    loc, log_std = logits.chunk(2, dim=-1)
    scale = torch.clamp(log_std, MIN_LOG_NN_OUTPUT, MAX_LOG_NN_OUTPUT).exp()
    unsquashed = loc + eps * scale
    # torch.distributions.Normal.log_prob, then the tanh Jacobian (RLlib's stable form).
    logp = (-((unsquashed - loc) ** 2) / (2 * scale**2) - scale.log() - _LOG_SQRT_2PI).sum(-1)
    logp = logp - (2.0 * (_LOG_2 - unsquashed - F.softplus(-2.0 * unsquashed))).sum(-1)
    action = torch.clamp(((torch.tanh(unsquashed) + 1.0) / 2.0) * 2.0 - 1.0, -1.0, 1.0)
    return action, logp


def make_sac_loss(module, *, gamma: float, target_entropy: float) -> Callable:
    """SAC's twin-Q continuous loss for ``module`` (a planned ``MoEGuideSACTorchRLModule``) as a tensor function.

    Returns ``loss(log_alpha, obs, actions, rewards, next_obs, terminateds, weights, n_step, eps, eps_next)``
    -> ``(total_loss, stats)`` with ``stats = (actor_loss, critic_loss, critic_twin_loss, alpha_loss,
    alpha, logp, q_curr, td_error)`` (detached), shapes ``obs: (B, obs_dim)``, ``actions, eps, eps_next:
    (B, act_dim)``, the rest ``(B,)``; ``log_alpha: (1,)``.
    """
    q_plans = module._q_plans
    if module._pi_plan is None or q_plans is None:
        raise ValueError(
            "make_sac_loss: the module's networks are not plain MLPs (no flat plans); use the eager learner"
        )
    pi_logits = module.policy_logits

    def sac_loss(log_alpha, obs, actions, rewards, next_obs, terminateds, weights, n_step, eps, eps_next):
        obs_actions = torch.cat([obs, actions], dim=-1)
        q_selected = run_plan(q_plans["qf"], obs_actions).squeeze(-1)
        q_twin_selected = run_plan(q_plans["qf_twin"], obs_actions).squeeze(-1)
        actions_resampled, logp = _squashed_gaussian(pi_logits(obs), eps)
        with torch.no_grad():
            actions_next, logp_next = _squashed_gaussian(pi_logits(next_obs), eps_next)
            next_obs_actions = torch.cat([next_obs, actions_next], dim=-1)
            q_target_next = torch.min(
                run_plan(q_plans["target_qf"], next_obs_actions), run_plan(q_plans["target_qf_twin"], next_obs_actions)
            ).squeeze(-1)
        obs_pi = torch.cat([obs, actions_resampled], dim=-1)
        q_curr = torch.min(
            run_plan(q_plans["qf"], obs_pi, detach_weights=True),
            run_plan(q_plans["qf_twin"], obs_pi, detach_weights=True),
        ).squeeze(-1)
        total_loss, _, stats = twin_q_loss(
            log_alpha=log_alpha,
            q_selected=q_selected,
            q_twin_selected=q_twin_selected,
            logp=logp,
            q_curr=q_curr,
            q_target_next=q_target_next,
            logp_next=logp_next,
            rewards=rewards,
            terminateds=terminateds,
            n_step=n_step,
            weights=weights,
            gamma=gamma,
            target_entropy=target_entropy,
        )
        return total_loss, stats

    return sac_loss


class CompiledSACLoss:
    """:func:`make_sac_loss` under ``torch.compile``, falling back to the same function eagerly.

    The first call compiles (seconds to a minute on these CPUs; timed in
    :attr:`compile_seconds`); a batch of another size or dtype compiles once more. If
    compiling fails (no C++ compiler, an unsupported op in a new torch), one warning says
    why and every call from then on runs the function eagerly -- the same maths, only slower.

    Args:
        module: The Learner's ``MoEGuideSACTorchRLModule`` (with flat plans).
        gamma, target_entropy: SAC's discount and entropy target (constants of the graph).
        cache_dir: inductor's on-disk cache (``TORCHINDUCTOR_CACHE_DIR``), so that later
            trials and restarts on this machine reuse the compiled kernels; None keeps
            torch's default (``/tmp/torchinductor_<user>``) or the variable already set.
    """

    def __init__(self, module, *, gamma: float, target_entropy: float, cache_dir: str | None = None) -> None:
        self.eager = make_sac_loss(module, gamma=gamma, target_entropy=target_entropy)
        if cache_dir:
            os.makedirs(cache_dir, exist_ok=True)
            os.environ[COMPILE_CACHE_ENV] = cache_dir
        self.compiled: Callable | None = torch.compile(self.eager, dynamic=False, fullgraph=True)
        #: Wall time of the calls that compiled (first call, and each new batch shape).
        self.compile_seconds = 0.0
        #: Why compiling failed (None: it did not).
        self.failure: str | None = None
        self._shapes: set = set()

    @property
    def active(self) -> bool:
        """Whether calls run compiled (False after a failed compile)."""
        return self.compiled is not None

    def __call__(self, *args):
        if self.compiled is None:
            return self.eager(*args)
        shape = tuple((tuple(a.shape), a.dtype) for a in args)
        if shape in self._shapes:
            return self.compiled(*args)
        start = time.perf_counter()
        try:
            out = self.compiled(*args)
        except Exception as err:  # noqa: BLE001 -- any compiler failure: eager, with one warning
            self.failure = f"{type(err).__name__}: {str(err).strip().splitlines()[0] if str(err).strip() else ''}"
            self.compiled = None
            warnings.warn(
                f"fast_path(compile=True): torch.compile failed ({self.failure}); the SAC update runs eagerly "
                "(the same maths, without the compiled speed-up)",
                RuntimeWarning,
                stacklevel=2,
            )
            return self.eager(*args)
        self.compile_seconds += time.perf_counter() - start
        self._shapes.add(shape)
        return out
