"""How far two fast learners drift apart on the same batches: torch's BLAS against oneDNN, next to the drift a
rounding-sized nudge of the weights causes on its own.

    python bench/update_divergence.py [--updates 600] [--nudge 3e-6] [--no-write] [--note TEXT]

Why: ``fast_path(gemm=...)`` changes only which library multiplies the learner's matrices -- float32 either way, the
summation order differs -- and a learning run cannot tell a rounding difference from a bug (SAC on Hopper-v5 at 20k
env steps ends anywhere between ~250 and ~600 by seed). This compares the maths directly. One Hopper-v5 fast-path
algorithm (method ``er``, uniform replay, batch 256, 2 x 256 nets, ``bench/throughput.py``'s settings) fills its
buffer past learning start; three learners then start from its learner's state and make ``--updates`` updates on
the same batches with the same random draws (``torch.manual_seed(update)`` before each):

* ``blas``: ``fast_path(gemm="blas")`` (the reference);
* ``onednn``: ``fast_path(gemm="onednn")``;
* ``blas, nudged``: ``gemm="blas"`` with every weight multiplied by ``1 + nudge * N(0, 1)`` at the start (seeded):
  how fast SAC's updates amplify a difference of the size of float32 rounding by themselves.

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


def _relative_difference(a: dict, b: dict) -> float:
    return max(((a[k] - b[k]).abs().max() / (a[k].abs().max() + 1e-12)).item() for k in a)


def run(updates: int, nudge: float) -> tuple[list[int], dict[str, list[float]], dict[str, list[float]]]:
    import ray
    import torch
    from ray.rllib.policy.sample_batch import MultiAgentBatch, SampleBatch

    torch.set_num_threads(1)
    ray.init(num_cpus=2, include_dashboard=False, log_to_driver=False)
    algos = {
        name: rllib_configs()["fast path, er, uniform replay"].fast_path(gemm=name.split(",")[0]).build_algo()
        for name in LEARNERS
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
    drift: dict[str, list[float]] = {name: [] for name in LEARNERS[1:]}
    log_alpha: dict[str, list[float]] = {name: [] for name in LEARNERS}
    for update in range(1, updates + 1):
        batch = source.local_replay_buffer.sample(256)
        for learner in learners.values():
            torch.manual_seed(update)  # SAC's forward pass samples actions: the same draws for every learner
            learner.update(
                batch=MultiAgentBatch({"default_policy": SampleBatch(dict(batch))}, env_steps=256),
                timesteps={"num_env_steps_sampled_lifetime": 10_000 + update},
            )
        if update in marks:
            reference = learners["blas"].module["default_policy"].state_dict()
            for name in LEARNERS[1:]:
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
    parser.add_argument("--no-write", action="store_true", help="print only")
    add_note_option(parser)
    args = parser.parse_args()
    if args.updates < 1 or not args.nudge > 0:
        parser.error(f"--updates {args.updates} / --nudge {args.nudge}: --updates >= 1 and --nudge > 0")
    sys.path.insert(0, os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
    from rllib_moeguide.rllib.fast.gemm import onednn_available

    if not onednn_available():
        raise SystemExit("this torch build has no oneDNN linear kernel: nothing to compare")
    marks, drift, log_alpha = run(args.updates, args.nudge)
    lines = [
        "| updates | onednn vs blas | blas, nudged vs blas | log(alpha): blas / onednn / nudged |",
        "|---:|---:|---:|---|",
        *[
            f"| {mark} | {drift['onednn'][i]:.2e} | {drift['blas, nudged'][i]:.2e} | "
            + " / ".join(f"{log_alpha[n][i]:.6f}" for n in LEARNERS)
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
        write_section("update divergence (torch's BLAS vs oneDNN)", body, notes=args.note, threads=1)
    return 0


if __name__ == "__main__":
    sys.exit(main())
