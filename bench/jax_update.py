"""The fast path's SAC update as one ``jax.jit`` program, timed against the torch update and SBX's (issue 61).

    python bench/jax_update.py --setup                              # make .venv-jax: this package, JAX, SBX
    .venv-jax/bin/python bench/jax_update.py --check                # the same update as the torch learner's
    .venv-jax/bin/python bench/jax_update.py [--rounds 10] [--updates 300] [--no-write] [--note TEXT]

This began as issue 61's prototype, with the maths written here; the maths now lives in the product
(:class:`rllib_moeguide.rllib.fast.jax_update.JaxSACUpdate`, ``fast_path(update="jax")``) and this script measures
that: the update built the learner's way (``learner.build_jax_update``) on one Hopper-v5 fast-path learner (method
``er``, uniform replay, batch 256, 2 x 256 nets) past learning start.

``--check``: for each of 10 batches from its replay buffer the JAX update starts from the torch learner's state (read
before the torch update), the torch learner makes its own update with two standard-normal draws from torch's
generator (RLlib's order), and the JAX update takes the same draws; printed: the largest relative difference of the
losses, the TD errors and every updated weight, targets included (float32 rounding: ~1e-6).

Timings (``--rounds`` rounds of ``--updates`` updates each, all parts interleaved -- SBX's too --, one process, the box
idle): per update

* ``torch eager``: the fast learner's ``update`` on a ready batch (what ``fast_path()`` runs);
* ``JAX``: ``JaxSACUpdate(batch)`` as the learner calls it: the batch put on the device, the jitted update, the stats
  and |TD| back to numpy (written to the buffer's priorities), the actor's new weights copied into the torch module --
  every host <-> device copy the learner makes, without the learner's bookkeeping around it;
* ``JAX update alone``: the jitted function on a batch already on the device;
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


# ---------------------------------------------------------------------- the learner and its JAX update
def build_algo():
    """One Hopper-v5 fast-path algorithm (method er, uniform replay, the paper's 2 x 256 nets, the torch update) past
    learning start."""
    import ray

    from throughput import rllib_configs

    ray.init(num_cpus=2, include_dashboard=False, log_to_driver=False)
    algo = rllib_configs()["fast path, er, uniform replay"].build_algo()
    algo.train()
    return algo


def torch_weights(module) -> dict:
    return {name: t.detach().numpy().copy() for name, t in module.state_dict().items()}


# ---------------------------------------------------------------------- --check
def check() -> int:
    """The product's JAX update (``learner.build_jax_update``, unregistered) against the torch learner's own update,
    10 times: both from the same state (read from torch before the torch update), batch and draws."""
    import numpy as np
    import torch
    from ray.rllib.policy.sample_batch import MultiAgentBatch, SampleBatch

    torch.set_num_threads(1)
    algo = build_algo()
    learner = algo.learner_group._learner
    module = learner.module[MID].unwrapped()
    update = learner.build_jax_update(MID)
    worst = {"losses": 0.0, "td": 0.0, "weights": 0.0}
    recorded, record = {}, learner._record_loss_stats

    def keep_stats(module_id, stats):  # the torch update's stats, in the JAX update's order (logged, then dropped)
        recorded[module_id] = [t.detach().numpy().copy() for t in stats]
        record(module_id, stats)

    learner._record_loss_stats = keep_stats

    def rel(a, ref):
        a, ref = np.asarray(a, np.float64), np.asarray(ref, np.float64)
        return float(np.abs(a - ref).max() / (np.abs(ref).max() + 1e-12))

    for step in range(10):
        update.from_torch()
        batch = algo.local_replay_buffer.sample(BATCH)
        torch.manual_seed(1000 + step)  # the torch update's two draws, in its order (current, then next actions)
        shape = (BATCH, batch["actions"].shape[-1])
        draws = (torch.empty(shape).normal_().numpy(), torch.empty(shape).normal_().numpy())
        torch.manual_seed(1000 + step)
        learner.update(
            batch=MultiAgentBatch({MID: SampleBatch(dict(batch))}, env_steps=BATCH),
            timesteps={"num_env_steps_sampled_lifetime": 10_000 + step},
        )
        want, stats = torch_weights(module), recorded.pop(MID)
        out = update(batch, target_update=True, draws=draws)
        update.to_torch()  # the JAX state written into the same module and optimizers
        got = torch_weights(module)
        names = ("actor_loss", "critic_loss", "critic_twin_loss", "alpha_loss")
        worst["losses"] = max(worst["losses"], *(rel(out[n], ref) for n, ref in zip(names, stats)))
        worst["td"] = max(worst["td"], rel(out["td_error"], stats[-1]))
        worst["weights"] = max(worst["weights"], *(rel(got[n], want[n]) for n in want))
        print(
            f"update {step}: actor {float(out['actor_loss']):.6f} (torch {float(stats[0]):.6f}), critic "
            f"{float(out['critic_loss']):.6f} ({float(stats[1]):.6f}); largest relative differences so far: losses "
            f"{worst['losses']:.2e}, |TD| {worst['td']:.2e}, updated weights {worst['weights']:.2e}",
            flush=True,
        )
    algo.stop()
    return 0 if max(worst.values()) < 1e-4 else 1


# ---------------------------------------------------------------------- timings
def timings(rounds: int, updates: int) -> dict:
    import jax
    import numpy as np
    from ray.rllib.policy.sample_batch import MultiAgentBatch, SampleBatch

    algo = build_algo()
    learner = algo.learner_group._learner
    runner = algo.env_runner_group.local_env_runner
    # The product's update, built the learner's way but not registered: the torch row below keeps updating with
    # torch. Its actor_to_torch writes the module the learner owns; the EnvRunner acts with its own copy, which the
    # learner would sync -- the copy into a torch module is the part this times.
    update = learner.build_jax_update(MID)
    update.from_torch()

    def torch_round():
        start = time.perf_counter()
        for i in range(updates):
            batch = algo.local_replay_buffer.sample(BATCH)
            learner.update(
                batch=MultiAgentBatch({MID: SampleBatch(dict(batch))}, env_steps=BATCH),
                timesteps={"num_env_steps_sampled_lifetime": 20_000 + i},
            )
        return (time.perf_counter() - start) / updates * 1e3

    def jax_round():
        start = time.perf_counter()
        for _ in range(updates):
            batch = algo.local_replay_buffer.sample(BATCH)
            out = update(batch, target_update=True)  # batch in, stats and |TD| out, actor weights to torch
            algo.local_replay_buffer.update_priorities(out["td_error"])  # a no-op for uniform replay
        return (time.perf_counter() - start) / updates * 1e3

    fixed = update.device_batch(algo.local_replay_buffer.sample(BATCH))
    tau = np.float32(update.tau)

    def jax_alone_round():
        start = time.perf_counter()
        for _ in range(updates):
            update.state, update.key, _ = update._update(update.state, update.key, fixed, tau)
        jax.block_until_ready(update.state["log_alpha"])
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
