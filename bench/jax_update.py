"""The fast path's SAC update as one ``jax.jit`` program (issue 61's prototype): would a JAX learner reach SBX?

    python bench/jax_update.py --setup                              # make .venv-jax: this package, JAX, SBX
    .venv-jax/bin/python bench/jax_update.py --check                # the same update as the torch learner's
    .venv-jax/bin/python bench/jax_update.py [--rounds 10] [--updates 300] [--no-write] [--note TEXT]

The update is the plugin's, term for term (:func:`rllib_moeguide.rllib.fast.compiled.make_sac_loss` and the fast
learner's step): twin critics on concat(obs, action) and their targets, the squashed-Gaussian actor (log-std clamped to
RLlib's [-5, 2], the tanh Jacobian in RLlib's stable form), the soft Bellman target with no bootstrap past termination,
Huber critic losses (delta 1) weighted by the replay's importance weights, |TD| averaged over both critics for the
priority write-back, the actor and temperature losses with RLlib's detachments, four Adams as RLlib's SAC learner
makes them (betas 0.9 / 0.999, eps 1e-7, the config's learning rates; torch's update rule, bias corrections
included) and the Polyak step ``target + tau (main - target)`` -- all one jitted function of (state, batch, key).
Plain JAX (no flax / optax): the weights are the torch module's, exported from its flat layer plans.

``--check``: one Hopper-v5 fast-path learner (method ``er``, batch 256, 2 x 256 nets) past learning start; for each of
10 batches from its replay buffer the JAX update starts from the torch learner's state with the same two
standard-normal draws (torch's generator, RLlib's order) and the torch learner makes its own update; printed: the
largest relative difference of the losses, the TD errors and every updated weight (float32 rounding: ~1e-6).

Timings (``--rounds`` rounds of ``--updates`` updates each, all parts interleaved -- SBX's too --, one process, the box
idle): per update

* ``torch eager``: the fast learner's ``update`` on a ready batch (what ``fast_path()`` runs);
* ``JAX``: the batch put on the device, the jitted update, the |TD| errors back to numpy, the actor's new weights
  copied into the torch module the EnvRunner acts with -- every host <-> device copy the learner would make;
* ``SBX train``: SBX's own ``SAC.train(gradient_steps=1)`` (its buffer sampling and jitted update).

and the projection: our env loop per env step (``env_runner.sample`` of one step, as training samples) plus each
update, against SBX's ``collect_rollouts`` plus ``train`` per env step measured here: env steps/s and the ratio to SBX.
Go / no-go (issue 61): the JAX row's projection at >= ~0.95 x SBX's.
"""

from __future__ import annotations

import argparse
import os
import statistics
import subprocess
import sys
import time

HERE = os.path.dirname(os.path.abspath(__file__))
ROOT = os.path.dirname(HERE)
sys.path.insert(0, HERE)

VENV = os.path.join(ROOT, ".venv-jax")
PACKAGES = (("torch==2.13.0",), ("-e", f"{ROOT}[dev]"), ("sbx-rl==0.28.0", "jax[cpu]"))
BATCH = 256
MID = "default_policy"
MIN_LOG_STD, MAX_LOG_STD = -5.0, 2.0  # ray.rllib.utils.numpy.MIN_LOG_NN_OUTPUT / MAX_LOG_NN_OUTPUT
ADAM_BETAS, ADAM_EPS = (0.9, 0.999), 1e-7  # RLlib's SACTorchLearner.configure_optimizers_for_module


def setup() -> int:
    """``--setup``: make (or complete) .venv-jax: CPU torch first, this package with its dev extras, SBX and JAX."""
    if not os.path.isfile(os.path.join(VENV, "bin", "python")):
        subprocess.run([sys.executable, "-m", "venv", VENV], check=True)
    for packages in PACKAGES:
        print(f"installing {' '.join(packages)} into {VENV} ...", flush=True)
        subprocess.run(
            [
                os.path.join(VENV, "bin", "python"),
                "-m",
                "pip",
                "install",
                "-q",
                "--disable-pip-version-check",
                *packages,
            ],
            check=True,
        )
    return 0


# ---------------------------------------------------------------------- the torch side
def build_algo():
    """One Hopper-v5 fast-path algorithm (method er, uniform replay, the paper's 2 x 256 nets) past learning start."""
    import ray

    from throughput import rllib_configs

    ray.init(num_cpus=2, include_dashboard=False, log_to_driver=False)
    algo = rllib_configs()["fast path, er, uniform replay"].build_algo()
    algo.train()
    return algo


def plan_params(plan) -> list:
    """A module's flat plan as ``[(weight, bias, relu after?)]``: its own parameter tensors (ReLU MLPs only)."""
    import torch
    import torch.nn as nn

    from rllib_moeguide.rllib.fast.module import LinearReLU

    layers = []
    for step in plan:
        if isinstance(step, LinearReLU):
            layers.append([step.layer.weight, step.layer.bias, True])
        elif isinstance(step, nn.Linear):
            layers.append([step.weight, step.bias, False])
        elif step is torch.relu and layers:  # the plan runs activations as functions
            layers[-1][2] = True
        else:
            raise SystemExit(f"bench/jax_update.py: the prototype ports ReLU MLPs only, found {type(step).__name__}")
    return [tuple(layer) for layer in layers]


def plan_layers(plan) -> list:
    """:func:`plan_params` as numpy: ``[(W (in, out), b (out,), relu after?)]``."""
    return [(w.detach().numpy().T.copy(), b.detach().numpy().copy(), relu) for w, b, relu in plan_params(plan)]


def torch_state(learner) -> dict:
    """The learner's networks, temperature and optimizer moments as numpy, in the prototype's layout."""
    import numpy as np

    module = learner.module[MID].unwrapped()
    if module._pi_log_std_clip is not None:
        raise SystemExit("bench/jax_update.py: a clipped log-std head is not ported")
    nets = {"pi": module._pi_plan, **module._q_plans}
    state = {name: plan_layers(plan) for name, plan in nets.items()}
    state["log_alpha"] = learner.curr_log_alpha[MID].detach().numpy().astype(np.float32).copy()
    return state


# ---------------------------------------------------------------------- the JAX side
def jax_update_fn(*, gamma: float, tau: float, target_entropy: float, lrs: dict, relus: dict):
    """``update(state, batch, eps, eps_next) -> (state, stats)``, jitted: the module docstring's maths."""
    import jax
    import jax.numpy as jnp

    log_sqrt_2pi, log_2 = float(jnp.log(jnp.sqrt(2 * jnp.pi))), float(jnp.log(2.0))
    b1, b2 = ADAM_BETAS

    def mlp(params, relu, x):
        for (w, b), r in zip(params, relu):
            x = x @ w + b
            if r:
                x = jax.nn.relu(x)
        return x

    def squashed(logits, eps):
        loc, log_std = jnp.split(logits, 2, axis=-1)
        scale = jnp.exp(jnp.clip(log_std, MIN_LOG_STD, MAX_LOG_STD))
        u = loc + eps * scale
        logp = (-((u - loc) ** 2) / (2 * scale**2) - jnp.log(scale) - log_sqrt_2pi).sum(-1)
        logp = logp - (2.0 * (log_2 - u - jax.nn.softplus(-2.0 * u))).sum(-1)
        return jnp.clip(jnp.tanh(u), -1.0, 1.0), logp

    def huber(x, y):
        d = jnp.abs(x - y)
        return jnp.where(d < 1.0, 0.5 * d**2, d - 0.5)

    def loss(trainable, frozen, batch, eps, eps_next):
        pi, qf, qf_twin, log_alpha = trainable["pi"], trainable["qf"], trainable["qf_twin"], trainable["log_alpha"]
        obs, actions = batch["obs"], batch["actions"]
        obs_actions = jnp.concatenate([obs, actions], -1)
        q_selected = mlp(qf, relus["qf"], obs_actions)[:, 0]
        q_twin_selected = mlp(qf_twin, relus["qf_twin"], obs_actions)[:, 0]
        resampled, logp = squashed(mlp(pi, relus["pi"], obs), eps)
        next_actions, logp_next = squashed(mlp(jax.lax.stop_gradient(pi), relus["pi"], batch["new_obs"]), eps_next)
        next_oa = jnp.concatenate([batch["new_obs"], next_actions], -1)
        q_target_next = jnp.minimum(
            mlp(frozen["target_qf"], relus["target_qf"], next_oa),
            mlp(frozen["target_qf_twin"], relus["target_qf_twin"], next_oa),
        )[:, 0]
        obs_pi = jnp.concatenate([obs, resampled], -1)
        q_curr = jnp.minimum(
            mlp(jax.lax.stop_gradient(qf), relus["qf"], obs_pi),
            mlp(jax.lax.stop_gradient(qf_twin), relus["qf_twin"], obs_pi),
        )[:, 0]
        alpha = jnp.exp(log_alpha)
        alpha_d = jax.lax.stop_gradient(alpha)
        q_target_next = q_target_next - alpha_d * logp_next
        y = jax.lax.stop_gradient(
            batch["rewards"] + gamma ** batch["n_step"] * (1.0 - batch["terminateds"]) * q_target_next
        )
        td = (jnp.abs(q_selected - y) + jnp.abs(q_twin_selected - y)) * 0.5
        critic = jnp.mean(batch["weights"] * huber(q_selected, y))
        critic_twin = jnp.mean(batch["weights"] * huber(q_twin_selected, y))
        actor = jnp.mean(alpha_d * logp - q_curr)
        temperature = -jnp.mean(log_alpha * (jax.lax.stop_gradient(logp) + target_entropy))
        return actor + critic + temperature + critic_twin, (actor, critic, critic_twin, temperature, td)

    def adam(params, grads, m, v, t, lr):
        """torch.optim.Adam's step (no weight decay, no amsgrad) on every leaf of ``params``."""
        leaves, tree = jax.tree_util.tree_flatten(params)
        g, mm, vv = (jax.tree_util.tree_leaves(x) for x in (grads, m, v))
        out_p, out_m, out_v = [], [], []
        for p, gi, mi, vi in zip(leaves, g, mm, vv):
            mi = b1 * mi + (1 - b1) * gi
            vi = b2 * vi + (1 - b2) * gi * gi
            denom = jnp.sqrt(vi) / jnp.sqrt(1 - b2**t) + ADAM_EPS
            out_p.append(p - (lr / (1 - b1**t)) * mi / denom)
            out_m.append(mi)
            out_v.append(vi)
        return tuple(jax.tree_util.tree_unflatten(tree, x) for x in (out_p, out_m, out_v))

    def update(state, batch, eps, eps_next):
        trainable = {k: state[k] for k in ("pi", "qf", "qf_twin", "log_alpha")}
        frozen = {k: state[k] for k in ("target_qf", "target_qf_twin")}
        grads, aux = jax.grad(loss, has_aux=True)(trainable, frozen, batch, eps, eps_next)
        t = state["step"] + 1
        new = dict(state, step=t, m=dict(state["m"]), v=dict(state["v"]))
        for name, lr in (("pi", lrs["actor"]), ("qf", lrs["critic"]), ("qf_twin", lrs["critic"]),
                         ("log_alpha", lrs["alpha"])):  # fmt: skip
            new[name], new["m"][name], new["v"][name] = adam(
                trainable[name], grads[name], state["m"][name], state["v"][name], t, lr
            )
        for target, main in (("target_qf", "qf"), ("target_qf_twin", "qf_twin")):
            new[target] = jax.tree_util.tree_map(lambda tp, mp: tp + tau * (mp - tp), state[target], new[main])
        return new, aux

    return jax.jit(update, donate_argnums=0)  # the old state's buffers are reused for the new one


def jax_state(torch_like: dict) -> tuple[dict, dict]:
    """(device state with zero Adam moments at step 0, which layers have a ReLU) from :func:`torch_state`."""
    import jax.numpy as jnp

    state, relus = {"m": {}, "v": {}, "step": jnp.zeros((), jnp.float32)}, {}
    for name, value in torch_like.items():
        if name == "log_alpha":
            state[name] = jnp.asarray(value)
            continue
        state[name] = [(jnp.asarray(w), jnp.asarray(b)) for w, b, _ in value]
        relus[name] = tuple(relu for _, _, relu in value)
    for name in ("pi", "qf", "qf_twin", "log_alpha"):
        zeros = lambda x: jnp.zeros_like(x)  # noqa: E731
        state["m"][name] = __import__("jax").tree_util.tree_map(zeros, state[name])
        state["v"][name] = __import__("jax").tree_util.tree_map(zeros, state[name])
    return state, relus


def with_optimizer_moments(state: dict, learner) -> dict:
    """``state`` with the torch learner's Adam moments and step (so one update from it is the learner's next)."""
    import jax.numpy as jnp

    module = learner.module[MID].unwrapped()
    moments, step = {}, None
    for _, optimizer in learner.get_optimizers_for_module(MID):
        for group in optimizer.param_groups:
            for p in group["params"]:
                s = optimizer.state.get(p, {})
                if s:
                    moments[id(p)] = (s["exp_avg"].numpy(), s["exp_avg_sq"].numpy())
                    step = float(s["step"])
    if step is None:
        return state
    new = dict(state, m=dict(state["m"]), v=dict(state["v"]), step=jnp.asarray(step, jnp.float32))
    for name in ("pi", "qf", "qf_twin"):
        plan = module._pi_plan if name == "pi" else module._q_plans[name]
        layers = plan_params(plan)
        for k, slot in ((0, "m"), (1, "v")):
            new[slot][name] = [(jnp.asarray(moments[id(w)][k].T), jnp.asarray(moments[id(b)][k])) for w, b, _ in layers]
    alpha = learner.curr_log_alpha[MID]
    if id(alpha) in moments:
        new["m"]["log_alpha"], new["v"]["log_alpha"] = (jnp.asarray(x) for x in moments[id(alpha)])
    return new


def device_batch(batch: dict) -> dict:
    import jax.numpy as jnp
    import numpy as np

    return {
        "obs": jnp.asarray(batch["obs"]),
        "actions": jnp.asarray(batch["actions"]),
        "rewards": jnp.asarray(batch["rewards"]),
        "new_obs": jnp.asarray(batch["new_obs"]),
        "terminateds": jnp.asarray(np.asarray(batch["terminateds"], np.float32)),
        "weights": jnp.asarray(batch["weights"]),
        "n_step": jnp.asarray(np.asarray(batch["n_step"], np.float32)),
    }


def update_fn_for(learner):
    config = learner.config.get_config_for_module(MID)
    lrs = {"actor": config.actor_lr, "critic": config.critic_lr, "alpha": config.alpha_lr}
    if not all(isinstance(v, float) for v in lrs.values()):
        raise SystemExit(f"bench/jax_update.py: learning-rate schedules are not ported ({lrs})")
    entropy = float(learner.target_entropy[MID])
    return lambda relus: jax_update_fn(gamma=config.gamma, tau=config.tau, target_entropy=entropy, lrs=lrs, relus=relus)


# ---------------------------------------------------------------------- --check
def check() -> int:
    import numpy as np
    import torch
    from ray.rllib.policy.sample_batch import MultiAgentBatch, SampleBatch

    from rllib_moeguide.rllib.fast.compiled import make_sac_loss

    torch.set_num_threads(1)
    algo = build_algo()
    learner = algo.learner_group._learner
    module = learner.module[MID].unwrapped()
    config = learner.config.get_config_for_module(MID)
    torch_loss = make_sac_loss(module, gamma=config.gamma, target_entropy=float(learner.target_entropy[MID]))
    make, update = update_fn_for(learner), None
    worst = {"losses": 0.0, "td": 0.0, "weights": 0.0}

    def rel(a, ref):
        a, ref = np.asarray(a, np.float64), np.asarray(ref, np.float64)
        return float(np.abs(a - ref).max() / (np.abs(ref).max() + 1e-12))

    for step in range(10):
        batch = algo.local_replay_buffer.sample(BATCH)
        state, relus = jax_state(torch_state(learner))
        state = with_optimizer_moments(state, learner)
        update = update or make(relus)
        torch.manual_seed(1000 + step)  # the update's two draws, in RLlib's order (current, then next actions)
        shape = (BATCH, batch["actions"].shape[-1])
        eps, eps_next = torch.empty(shape).normal_(), torch.empty(shape).normal_()
        new, (actor, critic, critic_twin, temperature, td) = update(
            state, device_batch(batch), eps.numpy(), eps_next.numpy()
        )
        t = {k: torch.from_numpy(np.asarray(v)) for k, v in batch.items()}
        with torch.no_grad():
            _, stats = torch_loss(
                learner.curr_log_alpha[MID], t["obs"], t["actions"], t["rewards"], t["new_obs"],
                t["terminateds"], t["weights"], t["n_step"], eps, eps_next,
            )  # fmt: skip
        worst["losses"] = max(
            worst["losses"], *(rel(a, b) for a, b in zip((actor, critic, critic_twin, temperature), stats[:4]))
        )
        worst["td"] = max(worst["td"], rel(td, stats[7]))
        torch.manual_seed(1000 + step)  # the learner draws the same two normals
        learner.update(
            batch=MultiAgentBatch({MID: SampleBatch(dict(batch))}, env_steps=BATCH),
            timesteps={"num_env_steps_sampled_lifetime": 10_000 + step},
        )
        after = torch_state(learner)
        for name in ("pi", "qf", "qf_twin", "target_qf", "target_qf_twin"):
            for (w, b), (tw, tb, _) in zip(new[name], after[name]):
                worst["weights"] = max(worst["weights"], rel(w, tw), rel(b, tb))
        worst["weights"] = max(worst["weights"], rel(new["log_alpha"], after["log_alpha"]))
        print(
            f"update {step}: actor {float(actor):.6f} (torch {float(stats[0]):.6f}), critic {float(critic):.6f} "
            f"({float(stats[1]):.6f}); largest relative differences so far: losses {worst['losses']:.2e}, |TD| "
            f"{worst['td']:.2e}, updated weights {worst['weights']:.2e}",
            flush=True,
        )
    algo.stop()
    return 0 if max(worst.values()) < 1e-4 else 1


# ---------------------------------------------------------------------- timings
def timings(rounds: int, updates: int) -> dict:
    import jax
    import numpy as np
    import torch
    from ray.rllib.policy.sample_batch import MultiAgentBatch, SampleBatch

    algo = build_algo()
    learner = algo.learner_group._learner
    state, relus = jax_state(torch_state(learner))
    update = update_fn_for(learner)(relus)
    act_dim = algo.local_replay_buffer.sample(1)["actions"].shape[-1]
    key = jax.random.PRNGKey(0)
    runner = algo.env_runner_group.local_env_runner
    acting_module = runner.module[MID] if hasattr(runner.module, "__getitem__") else runner.module
    acting = [p for w, b, _ in plan_params(acting_module.unwrapped()._pi_plan) for p in (w, b)]

    def torch_round():
        start = time.perf_counter()
        for i in range(updates):
            batch = algo.local_replay_buffer.sample(BATCH)
            learner.update(
                batch=MultiAgentBatch({MID: SampleBatch(dict(batch))}, env_steps=BATCH),
                timesteps={"num_env_steps_sampled_lifetime": 20_000 + i},
            )
        return (time.perf_counter() - start) / updates * 1e3

    @jax.jit
    def draws(key):  # the next key and the update's two standard-normal draws: one dispatch, not three
        key, k1, k2 = jax.random.split(key, 3)
        return key, jax.random.normal(k1, (BATCH, act_dim)), jax.random.normal(k2, (BATCH, act_dim))

    def jax_round():
        nonlocal state, key
        start = time.perf_counter()
        for _ in range(updates):
            batch = algo.local_replay_buffer.sample(BATCH)
            key, eps, eps_next = draws(key)
            state, aux = update(state, device_batch(batch), eps, eps_next)
            algo.local_replay_buffer.update_priorities(np.asarray(aux[4]))  # |TD| back (a no-op for uniform)
            # The actor's weights to the module the EnvRunner acts with: copied to the host as they are and
            # transposed by torch. (Transposing on the device, ``w.T``, dispatches one JAX op per layer that holds the
            # state's buffers, and the next update, which donates them, then copies the whole state: +4 ms.)
            host = [np.asarray(x) for w, b in state["pi"] for x in (w, b)]
            with torch.no_grad():
                for p, value in zip(acting, host):
                    p.copy_(torch.from_numpy(value).T if p.dim() == 2 else torch.from_numpy(value))
            del host  # zero-copy views of the state's buffers: gone before the next update donates them
        return (time.perf_counter() - start) / updates * 1e3

    fixed = device_batch(algo.local_replay_buffer.sample(BATCH))

    def jax_alone_round():
        nonlocal state, key
        start = time.perf_counter()
        for _ in range(updates):
            key, eps, eps_next = draws(key)
            state, aux = update(state, fixed, eps, eps_next)
        jax.block_until_ready(state["log_alpha"])
        return (time.perf_counter() - start) / updates * 1e3

    def env_round():
        start = time.perf_counter()
        for _ in range(updates):
            runner.sample(num_timesteps=1)
        return (time.perf_counter() - start) / updates * 1e3

    sbx_train_round, sbx_collect_round = sbx_rounds(updates)
    jax_round(), torch_round(), jax_alone_round(), sbx_train_round()  # warm-up: jit compile, caches
    ms = {"torch eager": [], "JAX": [], "JAX update alone": [], "env loop": [], "SBX train": [], "SBX collect": []}
    parts = [
        ("torch eager", torch_round),
        ("JAX", jax_round),
        ("JAX update alone", jax_alone_round),
        ("env loop", env_round),
        ("SBX", None),  # SBX's train then its collect (the collect's figure subtracts the train's just before)
    ]
    for r in range(rounds):  # each round starts one part later: no part always runs first, or after the same one
        for name, fn in parts[r % len(parts) :] + parts[: r % len(parts)]:
            if fn is None:
                ms["SBX train"].append(sbx_train_round())
                ms["SBX collect"].append(sbx_collect_round())
            else:
                ms[name].append(fn())
        print(f"round {r + 1}: " + ", ".join(f"{n} {v[-1]:.3f} ms" for n, v in ms.items()), flush=True)
    algo.stop()
    return ms


def sbx_rounds(updates: int):
    """SBX's own ``train`` (gradient_steps=1) and ``collect_rollouts`` per env step, in this process: two round
    functions for :func:`timings` to interleave with ours (``learn`` of ``updates`` env steps = collect + train)."""
    import gymnasium as gym
    import jax
    from sbx import SAC

    from sbx_sac import SAC_KWARGS

    model = SAC("MlpPolicy", gym.make("Hopper-v5"), **SAC_KWARGS, seed=0, verbose=0)
    model.learn(total_timesteps=2_000, progress_bar=False)  # past learning start, jitted
    last_train = []

    def train_round():
        start = time.perf_counter()
        for _ in range(updates):
            model.train(gradient_steps=1, batch_size=SAC_KWARGS["batch_size"])
        jax.block_until_ready(model.policy.qf_state.params)
        last_train.append((time.perf_counter() - start) / updates * 1e3)
        return last_train[-1]

    def collect_round():
        start = time.perf_counter()
        model.learn(total_timesteps=updates, reset_num_timesteps=False, progress_bar=False)
        jax.block_until_ready(model.policy.qf_state.params)
        total = (time.perf_counter() - start) / updates * 1e3
        return max(total - last_train[-1], 0.0)  # learn = collect + train per env step

    return train_round, collect_round


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--setup", action="store_true", help="make .venv-jax and exit")
    parser.add_argument("--check", action="store_true", help="compare the JAX update with the torch learner's")
    parser.add_argument("--rounds", type=int, default=10)
    parser.add_argument("--updates", type=int, default=300)
    parser.add_argument("--no-write", action="store_true", help="print only")
    from results import add_note_option, machine, write_section

    add_note_option(parser)
    args = parser.parse_args()
    if args.setup:
        return setup()
    try:
        import jax  # noqa: F401
    except ImportError:
        parser.error(
            "needs JAX: run `python bench/jax_update.py --setup`, then `.venv-jax/bin/python bench/jax_update.py`"
        )
    if args.check:
        return check()
    if args.rounds < 1 or args.updates < 10:
        parser.error("--rounds >= 1 and --updates >= 10")
    ms = timings(args.rounds, args.updates)
    med = {name: statistics.median(values) for name, values in ms.items()}
    sbx_step = med["SBX train"] + med["SBX collect"]
    rows = [
        "| per env step | ms (median of rounds) | projected env steps/s | vs SBX |",
        "|---|---:|---:|---:|",
    ]
    for name in ("torch eager", "JAX"):
        step = med["env loop"] + med[name]
        rows.append(f"| env loop + {name} update | {med['env loop']:.3f} + {med[name]:.3f} | {1e3 / step:.1f} | "
                    f"{sbx_step / step:.2f}x |")  # fmt: skip
    rows.append(
        f"| SBX collect + train | {med['SBX collect']:.3f} + {med['SBX train']:.3f} | {1e3 / sbx_step:.1f} | 1.00x |"
    )
    rows.append(
        "\nParts of the JAX row: the jitted update alone (a batch already on the device) "
        f"{med['JAX update alone']:.3f} ms; sampling, copies in and out {med['JAX'] - med['JAX update alone']:.3f} "
        "ms. Our torch eager update "
        f"{med['torch eager']:.3f} ms, SBX's train {med['SBX train']:.3f} ms."
    )
    per_round = sorted(
        (t + c) / (e + j) for t, c, e, j in zip(ms["SBX train"], ms["SBX collect"], ms["env loop"], ms["JAX"])
    )
    rows.append(
        f"The JAX row's projection vs SBX's round by round (both measured in the same round): {per_round[0]:.2f}x to "
        f"{per_round[-1]:.2f}x."
    )
    table = "\n".join(rows)
    print(table)
    if not args.no_write:
        body = (
            f"Hopper-v5, batch 256, 2 x 256 nets, {args.rounds} interleaved rounds of {args.updates} updates, one "
            f"process; machine: {machine()}. The JAX row includes the batch put on the device, |TD| back and the "
            f"actor's weights copied to the acting torch module every update.\n\n{table}"
        )
        write_section("JAX update prototype", body, notes=args.note)
    return 0


if __name__ == "__main__":
    sys.exit(main())
