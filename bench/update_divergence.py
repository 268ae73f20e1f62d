"""How far two fast learners drift apart on the same batches: torch's BLAS against oneDNN, next to the drift a
rounding-sized nudge of the weights causes on its own.

    python bench/update_divergence.py [--updates 600] [--nudge 3e-6] [--jax] [--no-write] [--note TEXT]

Why: ``fast_path(gemm=...)`` changes only which library multiplies the learner's matrices -- float32 either way, the
summation order differs -- and a learning run cannot tell a rounding difference from a bug (SAC on Hopper-v5 at 20k
env steps ends anywhere between ~250 and ~600 by seed). This compares the maths directly. One Hopper-v5 fast-path
algorithm (method ``er``, uniform replay, batch 256, 2 x 256 nets, ``bench/throughput.py``'s settings) fills its
buffer past learning start; three learners then start from its learner's state and make ``--updates`` updates on
the same batches with the same random draws (``torch.manual_seed(update)`` before each):

* ``blas``: ``fast_path(gemm="blas")`` (the reference);
* ``onednn``: ``fast_path(gemm="onednn")``;
* ``blas, nudged``: ``gemm="blas"`` with every weight multiplied by ``1 + nudge * N(0, 1)`` at the start (seeded):
  how fast SAC's updates amplify a difference of the size of float32 rounding by themselves;
* ``jax`` (``--jax``): ``fast_path(update="jax")``, the whole update as one XLA program, given the same two
  standard-normal draws per update as the torch learners (its own generator is not used here).

Reported after 1, 10, 50, 100, 200, 400, ... updates: the largest relative difference of any parameter tensor to
``blas`` (max |a - b| / max |a| over the tensor) and log(alpha) of each. oneDNN within the nudged learner's drift:
the two libraries differ by rounding, not by maths. One torch thread (the learners run in turn, in one process).
"""

from __future__ import annotations

import argparse
import os
import sys

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from results import add_note_option, machine, write_section  # noqa: E402
from throughput import rllib_configs  # noqa: E402

LEARNERS = ("blas", "onednn", "blas, nudged")
#: ``--jax``: also the JAX update (``fast_path(update="jax")``), fed the torch learners' draws.
JAX = "jax"


def _relative_difference(a: dict, b: dict) -> float:
    return max(((a[k] - b[k]).abs().max() / (a[k].abs().max() + 1e-12)).item() for k in a)


def run(
    updates: int, nudge: float, names: tuple[str, ...] = LEARNERS
) -> tuple[list[int], dict[str, list[float]], dict[str, list[float]]]:
    import ray
    import torch
    from ray.rllib.policy.sample_batch import MultiAgentBatch, SampleBatch

    torch.set_num_threads(1)
    ray.init(num_cpus=2, include_dashboard=False, log_to_driver=False)
    config = rllib_configs()["fast path, er, uniform replay"]
    algos = {
        name: (
            config.copy().fast_path(update="jax") if name == JAX else config.copy().fast_path(gemm=name.split(",")[0])
        ).build_algo()
        for name in names
    }
    source = algos["blas"]
    source.train()  # past learning start: a filled buffer
    learners = {name: algo.learner_group._learner for name, algo in algos.items()}
    state = learners["blas"].get_state()
    for name, learner in learners.items():
        if name != "blas":
            learner.set_state(state)
        with torch.no_grad():
            learner.curr_log_alpha["default_policy"].copy_(learners["blas"].curr_log_alpha["default_policy"])
    with torch.no_grad():
        generator = torch.Generator().manual_seed(123)
        for p in learners["blas, nudged"].module["default_policy"].parameters():
            p.mul_(1 + nudge * torch.randn(p.shape, generator=generator))
    marks = sorted({1, 10, 50, 100, 200, *range(400, updates + 1, 200), updates} & set(range(1, updates + 1)))
    drift: dict[str, list[float]] = {name: [] for name in names[1:]}
    log_alpha: dict[str, list[float]] = {name: [] for name in names}
    for update in range(1, updates + 1):
        batch = source.local_replay_buffer.sample(256)
        for name, learner in learners.items():
            torch.manual_seed(update)  # SAC's forward pass samples actions: the same draws for every learner
            if name == JAX:  # the torch update's two draws, in its order (current, then next actions)
                shape = (256, batch["actions"].shape[-1])
                draws = (torch.empty(shape).normal_().numpy(), torch.empty(shape).normal_().numpy())
                learner._jax_update_for("default_policy")(batch, target_update=True, draws=draws)
                continue
            learner.update(
                batch=MultiAgentBatch({"default_policy": SampleBatch(dict(batch))}, env_steps=256),
                timesteps={"num_env_steps_sampled_lifetime": 10_000 + update},
            )
        if update in marks:
            if JAX in learners:
                learners[JAX].sync_jax_to_torch()
            reference = learners["blas"].module["default_policy"].state_dict()
            for name in names[1:]:
                drift[name].append(
                    _relative_difference(reference, learners[name].module["default_policy"].state_dict())
                )
            for name, learner in learners.items():
                log_alpha[name].append(learner.curr_log_alpha["default_policy"].item())
            print(f"{update} updates: " + ", ".join(f"{n} {drift[n][-1]:.2e}" for n in drift), flush=True)
    for algo in algos.values():
        algo.stop()
    return marks, drift, log_alpha


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--updates", type=int, default=600, help="updates per learner")
    parser.add_argument("--nudge", type=float, default=3e-6, help="relative size of the nudged learner's nudge")
    parser.add_argument("--jax", action="store_true", help="also the JAX update (fast_path(update='jax'))")
    parser.add_argument("--no-write", action="store_true", help="print only")
    add_note_option(parser)
    args = parser.parse_args()
    if args.updates < 1 or not args.nudge > 0:
        parser.error(f"--updates {args.updates} / --nudge {args.nudge}: --updates >= 1 and --nudge > 0")
    sys.path.insert(0, os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
    from rllib_moeguide.rllib.fast.gemm import onednn_available

    if not onednn_available():
        raise SystemExit("this torch build has no oneDNN linear kernel: nothing to compare")
    names = (*LEARNERS, JAX) if args.jax else LEARNERS
    marks, drift, log_alpha = run(args.updates, args.nudge, names)
    lines = [
        "| updates | "
        + " | ".join(f"{n} vs blas" for n in names[1:])
        + f" | log(alpha): {' / '.join(n.replace('blas, nudged', 'nudged') for n in names)} |",
        "|---:|" + "---:|" * (len(names) - 1) + "---|",
        *[
            f"| {mark} | "
            + " | ".join(f"{drift[n][i]:.2e}" for n in names[1:])
            + " | "
            + " / ".join(f"{log_alpha[n][i]:.6f}" for n in names)
            + " |"
            for i, mark in enumerate(marks)
        ],
    ]
    table = "\n".join(lines)
    print(table)
    if not args.no_write:
        body = (
            "Hopper-v5 fast learners (method er, batch 256, 2 x 256 nets) from one state, the same batches and random "
            f"draws, {args.updates} updates each, one torch thread; `blas, nudged`: every weight times 1 + "
            f"{args.nudge:g} N(0, 1) at the start. Figures: the largest relative difference of any parameter tensor to "
            f"the `blas` learner's; machine: {machine(1)}.\n\n{table}"
        )
        if args.jax:
            body += (
                "\n\n`jax`: `fast_path(update='jax')` from the same state on the same batches, given the torch "
                "learners' two standard-normal draws per update (XLA's own threads)."
            )
        title = "update divergence (torch's BLAS vs oneDNN" + (" vs JAX)" if args.jax else ")")
        write_section(title, body, notes=args.note, threads=1)
    return 0


if __name__ == "__main__":
    sys.exit(main())
