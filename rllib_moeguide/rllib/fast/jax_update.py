"""The fast learner's SAC update as one ``jax.jit`` program: ``fast_path(update="jax")``.

Why: the eager torch update of the paper's 2 x 256 nets at batch 256 is ~1,350 dispatched ops; its matrix products
are level with JAX's, the rest is per-op overhead that XLA removes by fusing the whole update -- forward passes,
losses, gradients, four Adams and the Polyak step -- into one executable, as SBX does (``bench/jax_update.py``
measured it before this was built: README "Speed").

The maths is the torch learner's term for term (:func:`rllib_moeguide.rllib.fast.compiled.make_sac_loss`, RLlib's
``SACTorchLearner``): twin critics on concat(obs, action) and their targets, the squashed-Gaussian actor (the head's
log-std clip, then RLlib's [-5, 2]; the tanh Jacobian in RLlib's stable form), the soft Bellman target
``r + gamma^n (1 - terminated) (min target Q - alpha log pi)``, Huber critic losses (delta 1) weighted by the replay's
importance weights, |TD| averaged over both critics (the priorities written back), the actor and temperature losses
with RLlib's detachments, torch's Adam rule with each optimizer's own learning rate, betas and eps (bias corrections
included), and ``target + tau (main - target)`` when ``target_network_update_freq`` says it is due. Equal up to float32
rounding (``tests/rllib/test_jax_update.py``: one update from the same weights, batch and draws).

What differs: the two standard-normal draws per update come from JAX's PRNG (seeded by the config's ``seed``), not
torch's generator -- the same distribution, other numbers, so a run with ``update="jax"`` is not the same run as one
with ``update="torch"`` draw for draw (compare them by seeds, as ``bench/parity.py`` does).

State: between updates JAX holds the networks, the temperature and the Adam moments; after every update the actor's
weights are copied into the torch module (the EnvRunner acts with them: the fast path's weight sync copies them on);
the critics, targets, temperature and Adam moments are written back into the torch module and optimizers whenever the
learner's state is read (:meth:`JaxSACUpdate.to_torch`, called by the learner's ``get_state``: checkpoints and weight
syncs), so the torch RLModule and RLlib's optimizer state stay the checkpoint's truth: a checkpoint written with the
JAX update restores into the torch update or plain RLlib, and back (``set_state`` makes the next update read
everything from torch again).

JAX is an optional dependency (``pip install 'rllib_moeguide[jax]'``); this module imports it only when an update is
built.
"""

from __future__ import annotations

import importlib.util
import logging
import math
from typing import Any

import numpy as np
import torch
import torch.nn.functional as F
from ray.rllib.utils.numpy import MAX_LOG_NN_OUTPUT, MIN_LOG_NN_OUTPUT

from rllib_moeguide.rllib.fast.gemm import OneDNNLinear
from rllib_moeguide.rllib.fast.module import LinearReLU

__all__ = ["JaxSACUpdate", "jax_available", "JAX_INSTALL", "UPDATES"]

logger = logging.getLogger(__name__)

#: ``fast_path(update=...)``: the fast learner's torch update, or the same update as one XLA program.
UPDATES = ("torch", "jax")
#: How to get JAX for ``update="jax"`` (in every error that asks for it).
JAX_INSTALL = "pip install 'rllib_moeguide[jax]'  (JAX's CPU wheel)"
#: The trainable networks, the optimizer each one's parameters belong to, and the frozen targets.
TRAINABLE = ("pi", "qf", "qf_twin")
TARGETS = (("target_qf", "qf"), ("target_qf_twin", "qf_twin"))
#: The batch columns one update reads.
BATCH_KEYS = ("obs", "actions", "rewards", "new_obs", "terminateds", "weights", "n_step")


def jax_available() -> bool:
    """True when ``jax`` can be imported here (checked without importing it)."""
    return importlib.util.find_spec("jax") is not None


def _import_jax():
    try:
        import jax
        import jax.numpy as jnp
    except ImportError as err:  # pragma: no cover - validate() refuses update="jax" without JAX first
        raise ImportError(f"fast_path(update='jax') needs JAX: {JAX_INSTALL}") from err
    return jax, jnp


def _activation(step, jax, jnp):
    """The JAX function for a plan's activation step (the plan runs torch's as functions)."""
    table = {
        torch.relu: jax.nn.relu,
        torch.tanh: jnp.tanh,
        torch.sigmoid: jax.nn.sigmoid,
        F.silu: jax.nn.silu,
        F.elu: jax.nn.elu,
    }
    for fn, jfn in table.items():
        if step is fn:
            return jfn
    return None


def plan_layers(plan, name: str) -> tuple[list, tuple]:
    """A module's flat plan as ``([(weight, bias)] torch parameters, activation after each layer)``."""
    import jax
    import jax.numpy as jnp

    params, acts = [], []
    for step in plan:
        if isinstance(step, LinearReLU):
            params.append((step.layer.weight, step.layer.bias))
            acts.append(jax.nn.relu)
        elif type(step) in (torch.nn.Linear, OneDNNLinear):
            params.append((step.weight, step.bias))
            acts.append(None)
        else:
            fn = _activation(step, jax, jnp)
            if fn is None or not acts or acts[-1] is not None:
                raise ValueError(
                    f"fast_path(update='jax'): the {name} network has a step the JAX update does not port "
                    f"({getattr(step, '__name__', type(step).__name__)}); use fast_path(update='torch')"
                )
            acts[-1] = fn
    for _, bias in params:
        if bias is None:
            raise ValueError(
                f"fast_path(update='jax'): the {name} network has a linear layer without bias; use "
                "fast_path(update='torch')"
            )
    return params, tuple(acts)


class JaxSACUpdate:
    """One module's SAC update as a jitted JAX function, with the state it keeps between updates.

    Args:
        module: The Learner's ``MoEGuideSACTorchRLModule`` (unwrapped; twin Q, continuous actions, flat plans).
        optimizers: ``{"pi" | "qf" | "qf_twin" | "log_alpha": torch.optim.Adam}`` -- RLlib's SAC optimizers.
        log_alpha: The learner's ``curr_log_alpha`` tensor of this module (shape ``(1,)``).
        gamma, tau, target_entropy: The module's SAC settings (``target_entropy`` resolved, a float).
        seed: Seeds the update's random draws.
    """

    def __init__(
        self,
        module,
        optimizers: dict,
        log_alpha: torch.Tensor,
        *,
        gamma: float,
        tau: float,
        target_entropy: float,
        seed: int,
    ) -> None:
        jax, _ = _import_jax()
        if module._pi_plan is None or module._q_plans is None:
            raise ValueError(
                "fast_path(update='jax'): the module's networks are not plain MLPs with twin Q on a continuous "
                "action space (no flat plans); use fast_path(update='torch')"
            )
        self.module = module
        self.log_alpha = log_alpha
        self.optimizers = optimizers
        self._nets: dict[str, list] = {}
        acts = {}
        for name, plan in (("pi", module._pi_plan), *module._q_plans.items()):
            self._nets[name], acts[name] = plan_layers(plan, name)
        hyper = {name: _adam_settings(name, opt) for name, opt in optimizers.items()}
        self.seed = int(seed)
        self.key = jax.random.PRNGKey(self.seed)
        update, update_with = _make_update(
            gamma=float(gamma),
            target_entropy=float(target_entropy),
            hyper=hyper,
            acts=acts,
            log_std_clip=module._pi_log_std_clip,
        )
        self._update = jax.jit(update, donate_argnums=0)  # the old state's buffers become the new state's
        self._update_with = jax.jit(update_with, donate_argnums=0)
        self.state: dict | None = None  # read from torch before the first update (from_torch)
        self.torch_behind = False  # the torch critics, targets, temperature, moments lag the JAX state
        self.tau = float(tau)
        self._actor = self._params_of("pi")  # what actor_to_torch writes after every update

    # ------------------------------------------------------------------ torch <-> JAX
    def from_torch(self) -> None:
        """(Re)read networks, temperature and Adam state from the torch module and optimizers."""
        _, jnp = _import_jax()
        state: dict[str, Any] = {"m": {}, "v": {}, "step": {}}
        for name, layers in self._nets.items():
            state[name] = [(jnp.asarray(_np(w).T), jnp.asarray(_np(b))) for w, b in layers]
        state["log_alpha"] = jnp.asarray(_np(self.log_alpha))
        for name, optimizer in self.optimizers.items():
            params = self._params_of(name)
            moments = [optimizer.state.get(p, {}) for p in params]
            steps = {float(s["step"]) for s in moments if "step" in s}
            if len(steps) > 1:
                raise ValueError(
                    f"fast_path(update='jax'): the {name} optimizer's parameters have taken different numbers of "
                    f"steps ({sorted(steps)}); the JAX update keeps one per optimizer"
                )
            state["step"][name] = jnp.asarray(steps.pop() if steps else 0.0, jnp.float32)
            for slot, key in (("m", "exp_avg"), ("v", "exp_avg_sq")):
                leaves = [
                    _np(s[key]) if key in s else np.zeros(tuple(p.shape), np.float32) for p, s in zip(params, moments)
                ]
                state[slot][name] = self._as_tree(name, leaves, jnp)
        self.state = state
        self.torch_behind = False

    def to_torch(self) -> None:
        """Write the JAX state into the torch module (all networks), ``log_alpha`` and the optimizers' state."""
        if self.state is None or not self.torch_behind:
            return
        state = self.state
        with torch.no_grad():
            for name, layers in self._nets.items():
                for (w, b), (jw, jb) in zip(layers, state[name]):
                    w.copy_(torch.from_numpy(np.array(jw)).T)
                    b.copy_(torch.from_numpy(np.array(jb)))
            self.log_alpha.copy_(torch.from_numpy(np.array(state["log_alpha"])))
            for name, optimizer in self.optimizers.items():
                step = float(state["step"][name])
                leaves = self._leaves(name, state["m"][name]), self._leaves(name, state["v"][name])
                for p, m, v in zip(self._params_of(name), *leaves):
                    s = optimizer.state[p]
                    s["step"] = torch.tensor(step, dtype=torch.float32)
                    # Own C-contiguous copies: a transposed view copied keeps its F order (the fused Adam kernel would
                    # read it as C), and a view would alias JAX's buffers, which the next update reuses.
                    s["exp_avg"] = torch.from_numpy(np.array(m, order="C")).reshape(p.shape)
                    s["exp_avg_sq"] = torch.from_numpy(np.array(v, order="C")).reshape(p.shape)
        self.torch_behind = False

    def actor_to_torch(self, actor: list[np.ndarray] | None = None) -> None:
        """Copy the actor's current weights into the torch module (what the EnvRunner acts with).

        ``actor``: the update's own torch-layout copy of them, already on the host (what :meth:`__call__` passes);
        None: read from the state."""
        if actor is None:
            # Copied to the host as they are and transposed there: a device-side ``w.T`` of the state would hold its
            # buffers, and the next update, which donates them, would then copy the whole state (~4 ms).
            actor = [np.asarray(x).T if x.ndim == 2 else np.asarray(x) for pair in self.state["pi"] for x in pair]
        for p, value in zip(self._actor, actor):
            np.copyto(p.detach().numpy(), value)  # into the parameter's own storage: one copy, no torch dispatch

    # ------------------------------------------------------------------ one update
    def __call__(
        self, batch: dict[str, np.ndarray], *, target_update: bool, draws: tuple | None = None
    ) -> dict[str, np.ndarray]:
        """One update on ``batch`` (obs, actions, rewards, new_obs, terminateds, weights, n_step as numpy);
        returns the torch learner's stats as numpy: actor_loss, critic_loss, critic_twin_loss, alpha_loss, alpha
        (before the update), logp, q_curr, td_error.

        ``draws``: the two standard-normal ``(batch, act_dim)`` arrays to use instead of the PRNG's (which is then
        not advanced) -- to compare one update with the torch learner's on its own draws
        (``bench/update_divergence.py``, the tests)."""
        jax, _ = _import_jax()
        if self.state is None:
            self.from_torch()
        # Host arrays straight into the jitted call: its C++ dispatch puts them on the device, cheaper than one
        # jnp.asarray per column.
        host = {key: np.asarray(batch[key], np.float32) for key in BATCH_KEYS}
        tau = np.float32(self.tau if target_update else 0.0)  # 0: target + 0 (main - target) = target, exactly
        if draws is None:
            self.state, self.key, out = self._update(self.state, self.key, host, tau)
        else:
            eps, eps_next = (np.asarray(d, np.float32) for d in draws)
            self.state, out = self._update_with(self.state, host, tau, eps, eps_next)
        self.torch_behind = True
        stats, finite, actor = jax.device_get(out)  # one wait for the update; its outputs (not the state) as numpy
        self.actor_to_torch(actor)
        if not bool(finite):
            logger.warning(
                "fast_path(update='jax'): an update's gradients contain nan/inf; set to zero (nan) or the largest "
                "float (inf), as RLlib's torch learner does by default"
            )
        names = ("actor_loss", "critic_loss", "critic_twin_loss", "alpha_loss", "alpha", "logp", "q_curr", "td_error")
        return {name: np.array(value) for name, value in zip(names, stats)}  # writable copies (torch.from_numpy)

    @staticmethod
    def device_batch(batch: dict[str, np.ndarray]) -> dict:
        """``batch``'s columns the update reads, as float32 JAX arrays on the default device (one transfer)."""
        jax, _ = _import_jax()
        return jax.device_put({key: np.asarray(batch[key], np.float32) for key in BATCH_KEYS})

    def get_key(self) -> list[int]:
        return [int(x) for x in np.asarray(self.key).reshape(-1)]

    def set_key(self, key: list[int]) -> None:
        _, jnp = _import_jax()
        self.key = jnp.asarray(np.asarray(key, dtype=np.uint32))

    def reset_key(self, key: list[int] | None) -> None:
        """``key`` (from :meth:`get_key`), or None: the seed's key, as at the start of a run."""
        if key is None:
            jax, _ = _import_jax()
            self.key = jax.random.PRNGKey(self.seed)
        else:
            self.set_key(key)

    # ------------------------------------------------------------------ helpers
    def _params_of(self, name: str) -> list[torch.Tensor]:
        if name == "log_alpha":
            return [self.log_alpha]
        return [p for pair in self._nets[name] for p in pair]

    def _as_tree(self, name, leaves, jnp):
        """Torch-layout leaves (weight (out, in), bias) as the state's tree for ``name``."""
        if name == "log_alpha":
            return jnp.asarray(leaves[0])
        it = iter(leaves)
        return [(jnp.asarray(np.ascontiguousarray(w.T)), jnp.asarray(b)) for w, b in zip(it, it)]

    def _leaves(self, name, tree) -> list[np.ndarray]:
        """The state's tree for ``name`` as torch-layout numpy leaves."""
        if name == "log_alpha":
            return [np.asarray(tree)]
        return [x for w, b in tree for x in (np.asarray(w).T, np.asarray(b))]


def _np(t: torch.Tensor) -> np.ndarray:
    return t.detach().cpu().numpy().astype(np.float32, copy=True)


def _adam_settings(name: str, optimizer) -> dict:
    """lr, betas and eps of an RLlib SAC optimizer, refused where the JAX update does not follow torch's."""
    if not isinstance(optimizer, torch.optim.Adam) or len(optimizer.param_groups) != 1:
        raise ValueError(
            f"fast_path(update='jax'): the {name} optimizer is {type(optimizer).__name__} with "
            f"{len(optimizer.param_groups)} parameter groups; the JAX update ports one torch.optim.Adam group"
        )
    group = optimizer.param_groups[0]
    for key, plain in (("weight_decay", 0), ("amsgrad", False), ("maximize", False)):
        if group.get(key, plain) != plain:
            raise ValueError(
                f"fast_path(update='jax'): the {name} optimizer has {key}={group[key]!r}; the JAX update ports "
                f"Adam with {key}={plain!r}"
            )
    lr = group["lr"]
    lr = float(lr.item() if torch.is_tensor(lr) else lr)
    return {"lr": lr, "b1": float(group["betas"][0]), "b2": float(group["betas"][1]), "eps": float(group["eps"])}


def _make_update(*, gamma: float, target_entropy: float, hyper: dict, acts: dict, log_std_clip: float | None):
    """``update(state, key, batch, tau) -> (state, key, (stats, finite, actor))`` and ``update_with(state, batch, tau,
    eps, eps_next) -> (state, (stats, finite, actor))``: the module docstring's maths, to be jitted."""
    import jax
    import jax.numpy as jnp

    log_sqrt_2pi, log_2 = math.log(math.sqrt(2 * math.pi)), math.log(2.0)
    sg = jax.lax.stop_gradient

    def mlp(params, name, x):
        for (w, b), act in zip(params, acts[name]):
            x = x @ w + b
            if act is not None:
                x = act(x)
        return x

    def squashed(logits, eps):
        loc, log_std = jnp.split(logits, 2, axis=-1)
        if log_std_clip is not None:  # the policy head's own clip (policy_logits), then RLlib's range
            log_std = jnp.clip(log_std, -log_std_clip, log_std_clip)
        scale = jnp.exp(jnp.clip(log_std, MIN_LOG_NN_OUTPUT, MAX_LOG_NN_OUTPUT))
        u = loc + eps * scale
        logp = (-((u - loc) ** 2) / (2 * scale**2) - jnp.log(scale) - log_sqrt_2pi).sum(-1)
        logp = logp - (2.0 * (log_2 - u - jax.nn.softplus(-2.0 * u))).sum(-1)
        return jnp.clip(((jnp.tanh(u) + 1.0) / 2.0) * 2.0 - 1.0, -1.0, 1.0), logp

    def huber(x, y):
        d = jnp.abs(x - y)
        return jnp.where(d < 1.0, 0.5 * d**2, d - 0.5)

    def loss(trainable, frozen, batch, eps, eps_next):
        pi, qf, qf_twin, log_alpha = trainable["pi"], trainable["qf"], trainable["qf_twin"], trainable["log_alpha"]
        obs, actions, new_obs = batch["obs"], batch["actions"], batch["new_obs"]
        obs_actions = jnp.concatenate([obs, actions], -1)
        q_selected = mlp(qf, "qf", obs_actions)[:, 0]
        q_twin_selected = mlp(qf_twin, "qf_twin", obs_actions)[:, 0]
        resampled, logp = squashed(mlp(pi, "pi", obs), eps)
        next_actions, logp_next = squashed(mlp(sg(pi), "pi", new_obs), eps_next)
        next_oa = jnp.concatenate([new_obs, next_actions], -1)
        q_target_next = jnp.minimum(
            mlp(frozen["target_qf"], "target_qf", next_oa), mlp(frozen["target_qf_twin"], "target_qf_twin", next_oa)
        )[:, 0]
        obs_pi = jnp.concatenate([obs, resampled], -1)
        q_curr = jnp.minimum(mlp(sg(qf), "qf", obs_pi), mlp(sg(qf_twin), "qf_twin", obs_pi))[:, 0]
        alpha = jnp.exp(log_alpha)
        alpha_d = sg(alpha)
        q_target_next = q_target_next - alpha_d * logp_next
        y = sg(batch["rewards"] + gamma ** batch["n_step"] * (1.0 - batch["terminateds"]) * q_target_next)
        td = (jnp.abs(q_selected - y) + jnp.abs(q_twin_selected - y)) * 0.5
        critic = jnp.mean(batch["weights"] * huber(q_selected, y))
        critic_twin = jnp.mean(batch["weights"] * huber(q_twin_selected, y))
        actor = jnp.mean(alpha_d * logp - q_curr)
        temperature = -jnp.mean(log_alpha * (sg(logp) + target_entropy))
        stats = (actor, critic, critic_twin, temperature, alpha_d, sg(logp), sg(q_curr), sg(td))
        return actor + critic + temperature + critic_twin, stats

    def adam(params, grads, m, v, t, h):
        """torch.optim.Adam's step (no weight decay, no amsgrad) on every leaf of ``params``."""
        b1, b2, lr, eps = h["b1"], h["b2"], h["lr"], h["eps"]
        new_m = jax.tree_util.tree_map(lambda mi, g: b1 * mi + (1 - b1) * g, m, grads)
        new_v = jax.tree_util.tree_map(lambda vi, g: b2 * vi + (1 - b2) * g * g, v, grads)
        step_size, root = lr / (1 - b1**t), jnp.sqrt(1 - b2**t)
        new_p = jax.tree_util.tree_map(lambda p, mi, vi: p - step_size * mi / (jnp.sqrt(vi) / root + eps), params,
                                       new_m, new_v)  # fmt: skip
        return new_p, new_m, new_v

    def update_with(state, batch, tau, eps, eps_next):
        trainable = {k: state[k] for k in (*TRAINABLE, "log_alpha")}
        frozen = {k: state[k] for k, _ in TARGETS}
        grads, stats = jax.grad(loss, has_aux=True)(trainable, frozen, batch, eps, eps_next)
        leaves = jax.tree_util.tree_leaves(grads)
        finite = jnp.all(jnp.stack([jnp.all(jnp.isfinite(g)) for g in leaves]))
        # RLlib's torch learner (torch_skip_nan_gradients=False, the default) steps with nan -> 0, inf -> the
        # largest float: torch.nan_to_num, as jnp.nan_to_num does (a no-op on finite gradients).
        grads = jax.tree_util.tree_map(jnp.nan_to_num, grads)
        new = dict(state, m=dict(state["m"]), v=dict(state["v"]), step=dict(state["step"]))
        for name in (*TRAINABLE, "log_alpha"):
            t = state["step"][name] + 1.0
            new[name], new["m"][name], new["v"][name] = adam(
                trainable[name], grads[name], state["m"][name], state["v"][name], t, hyper[name]
            )
            new["step"][name] = t
        for target, main in TARGETS:
            new[target] = jax.tree_util.tree_map(lambda tp, mp: tp + tau * (mp - tp), state[target], new[main])
        # The new actor in torch's layout (weight (out, in)) as outputs of their own: the host reads them without
        # holding the state's buffers, which the next update donates.
        actor = [x for w, b in new["pi"] for x in (w.T, b)]
        return new, (stats, finite, actor)

    def update(state, key, batch, tau):
        key, k1, k2 = jax.random.split(key, 3)
        shape = batch["actions"].shape
        new, out = update_with(state, batch, tau, jax.random.normal(k1, shape), jax.random.normal(k2, shape))
        return new, key, out

    return update, update_with
