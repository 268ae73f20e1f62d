"""Similarity-model speed: fit time of 3000 full-batch epochs and loss+reward cost per state.

    python bench/similarity.py [--repeats 3] [--no-write]

Goals (foundation issue): fit of 3000 epochs on 2,000 states x 17 features with 4 experts
<= 10 s on 2 cores; loss + reward <= 2 us per state at batch 256 and above.
The fit set is the paper's HalfCheetah model shape (17 features, 4 experts, bottleneck 7).
Prints as it goes and writes its section of bench/RESULTS.md.
"""

from __future__ import annotations

import argparse
import os
import subprocess
import sys
import textwrap
import time

import numpy as np

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from results import write_section  # noqa: E402
from rllib_moeguide.rewards import RewardMapping  # noqa: E402
from rllib_moeguide.similarity import MixtureOfAutoencoders, VariationalAutoencoder  # noqa: E402

FIT_GOAL_S = 10.0
SCORE_GOAL_US = 2.0


def states(n: int, d: int, seed: int = 0) -> np.ndarray:
    """Correlated low-rank states with noise, like joint angles/velocities of a gait."""
    rng = np.random.default_rng(seed)
    t = rng.uniform(0, 2 * np.pi, size=(n, 1))
    basis = rng.normal(size=(6, d))
    feats = np.concatenate([np.sin(k * t) for k in (1, 2, 3)] + [np.cos(k * t) for k in (1, 2, 3)], axis=1)
    return (feats @ basis + 0.05 * rng.normal(size=(n, d))).astype(np.float32)


def time_fit(make, x, repeats: int) -> float:
    best = np.inf
    for _ in range(repeats):
        model = make()
        start = time.perf_counter()
        model.fit(x, epochs=3000, seed=0)
        best = min(best, time.perf_counter() - start)
    return best


def time_score(model, mapping, x, min_seconds: float = 0.5) -> float:
    """Best-of-5 microseconds per state of mapping(model.loss(x))."""
    mapping(model.loss(x))  # warm-up
    calls = max(1, int(min_seconds / 5 / max(1e-5, _one(model, mapping, x))))
    best = np.inf
    for _ in range(5):
        start = time.perf_counter()
        for _ in range(calls):
            mapping(model.loss(x))
        best = min(best, (time.perf_counter() - start) / calls)
    return best / len(x) * 1e6


def _one(model, mapping, x) -> float:
    start = time.perf_counter()
    mapping(model.loss(x))
    return time.perf_counter() - start


ALLOCATOR_PROBE = textwrap.dedent(
    """
    import resource, sys, time
    sys.path.insert(0, %r)
    from similarity import states
    from rllib_moeguide.similarity import MixtureOfAutoencoders
    x = states(2000, 17)
    MixtureOfAutoencoders(17, num_experts=4, bottleneck=7).fit(x, epochs=50)
    faults = resource.getrusage(resource.RUSAGE_SELF).ru_minflt
    start = time.perf_counter()
    MixtureOfAutoencoders(17, num_experts=4, bottleneck=7).fit(x, epochs=500)
    seconds = time.perf_counter() - start
    print(seconds / 500 * 1e3, (resource.getrusage(resource.RUSAGE_SELF).ru_minflt - faults) / 500)
    """
) % os.path.dirname(os.path.abspath(__file__))


def allocator_effect() -> list[tuple[str, float, float]]:
    """ms/epoch and minor page faults/epoch with and without keep_freed_memory (fresh processes)."""
    rows = []
    for label, value in (("glibc defaults (RLLIB_MOEGUIDE_MALLOPT=0)", "0"), ("keep_freed_memory (default)", "1")):
        env = dict(os.environ, RLLIB_MOEGUIDE_MALLOPT=value)
        out = subprocess.run(
            [sys.executable, "-c", ALLOCATOR_PROBE], env=env, capture_output=True, text=True, check=True
        ).stdout
        ms, faults = (float(v) for v in out.split())
        rows.append((label, ms, faults))
        print(f"  {label:<45} {ms:6.2f} ms/epoch  {faults:8.0f} page faults/epoch", flush=True)
    return rows


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--repeats", type=int, default=3, help="fits per configuration (best is reported)")
    parser.add_argument("--no-write", action="store_true", help="print only, do not touch bench/RESULTS.md")
    args = parser.parse_args()

    x = states(2000, 17)
    fit_rows = []
    configs = [
        (
            "MoE 4 experts, bottleneck 7, hidden (32,) [defaults]",
            lambda: MixtureOfAutoencoders(17, num_experts=4, bottleneck=7),
        ),
        (
            "MoE 4 experts, bottleneck 7, hidden (64,)",
            lambda: MixtureOfAutoencoders(17, num_experts=4, bottleneck=7, hidden=(64,), gate_hidden=(64,)),
        ),
        ("MoE 2 experts, bottleneck 7, hidden (32,)", lambda: MixtureOfAutoencoders(17, num_experts=2, bottleneck=7)),
        ("Autoencoder, bottleneck 7, hidden (32,)", lambda: MixtureOfAutoencoders(17, num_experts=1, bottleneck=7)),
        ("VAE, bottleneck 7, hidden (32,)", lambda: VariationalAutoencoder(17, bottleneck=7)),
    ]
    print("fit: 3000 full-batch Adam epochs on 2000 x 17 states", flush=True)
    for name, make in configs:
        seconds = time_fit(make, x, args.repeats)
        fit_rows.append((name, seconds))
        print(f"  {name:<58} {seconds:6.2f} s", flush=True)

    mapping = RewardMapping(l_min=0.1, l_max=0.9, steepness=100, scale=1.0)
    model = MixtureOfAutoencoders(17, num_experts=4, bottleneck=7).fit(x, epochs=200)
    score_rows = []
    print("loss + reward per state (MoE 4 experts, default widths)", flush=True)
    for batch in (1, 256, 4096):
        us = time_score(model, mapping, states(batch, 17, seed=1))
        score_rows.append((batch, us))
        print(f"  batch {batch:>5}: {us:8.3f} us/state", flush=True)

    print("allocator: MoE 4 experts, 500 epochs, fresh process each", flush=True)
    alloc_rows = allocator_effect()

    goal_fit = fit_rows[0][1]
    body = [
        "Goals: 3000-epoch fit on 2,000 x 17 states with 4 experts <= 10 s; loss+reward <= 2 us/state at batch >= 256.",
        "",
        f"**Default MoE (4 experts) fit: {goal_fit:.2f} s — goal {'met' if goal_fit <= FIT_GOAL_S else 'NOT met'}. "
        f"Scoring at batch 256: {score_rows[1][1]:.2f} us/state — goal "
        f"{'met' if score_rows[1][1] <= SCORE_GOAL_US else 'NOT met'}.**",
        "",
        f"| fit: 3000 epochs, 2000 x 17 states (best of {args.repeats}) | seconds |",
        "|---|---:|",
        *[f"| {name} | {seconds:.2f} |" for name, seconds in fit_rows],
        "",
        "| loss + reward, batch | us / state |",
        "|---:|---:|",
        *[f"| {batch} | {us:.3f} |" for batch, us in score_rows],
        "",
        "| allocator (MoE 4 experts, 2000 x 17) | ms / epoch | minor page faults / epoch |",
        "|---|---:|---:|",
        *[f"| {label} | {ms:.2f} | {faults:.0f} |" for label, ms, faults in alloc_rows],
        "",
        "Timings on these VMs drift by up to +-30 % between runs minutes apart (shared cores, DAMON page",
        "reclaim); compare rows of one run, not across runs.",
    ]
    if not args.no_write:
        write_section("similarity", "\n".join(body))
    return 0


if __name__ == "__main__":
    sys.exit(main())
