"""The similarity model on its own, no RL: a MoE-GUIDE model on a generated Swimmer expert.

``python -m rllib_moeguide.tools.quickstart`` (about a minute; ``make run`` runs a Tune
sweep instead, see the README):

1. records one episode of the open-loop Swimmer expert (return ~351),
2. keeps every 5th state, as the paper does (200 states; the other 800 are held out),
3. fits the paper's Swimmer similarity model on them (3000 epochs of full-batch Adam),
4. scores the training states, the held-out expert states and states of a random
   policy, and maps the losses to intrinsic rewards with the paper's Swimmer mapping.

It prints how far apart the loss distributions are (ROC AUC) and what share of each
set the mapping rewards: a model and thresholds that guide well reward held-out expert
states and not random ones.
"""

from __future__ import annotations

import argparse
import sys
import time
from collections.abc import Sequence

from rllib_moeguide.calibration import REWARDED_SHARE, RandomPolicy, quantiles, roc_auc, split_held_out
from rllib_moeguide.demos import SWIMMER_OSCILLATOR, OpenLoopOscillator, rollout
from rllib_moeguide.rewards import RewardMapping
from rllib_moeguide.similarity import MixtureOfAutoencoders


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="python -m rllib_moeguide.tools.quickstart",
        description=__doc__.split("\n\n")[0],
        formatter_class=argparse.ArgumentDefaultsHelpFormatter,
    )
    parser.add_argument("--env", default="Swimmer-v5", help="MuJoCo env id (the oscillator settings are Swimmer's)")
    parser.add_argument("--gap", type=int, default=5, help="keep every gap-th demonstration state (paper: 5)")
    parser.add_argument("--num-experts", type=int, default=1, help="autoencoder experts (paper's Swimmer: 1)")
    parser.add_argument("--bottleneck", type=int, default=3, help="bottleneck width (paper's Swimmer: 3)")
    parser.add_argument("--epochs", type=int, default=3000, help="full-batch Adam epochs (paper: 3000)")
    parser.add_argument("--l-min", type=float, default=0.01, help="L_min of the mapping (paper's Swimmer: 0.01)")
    parser.add_argument("--l-max", type=float, default=0.1, help="L_max of the mapping (paper's Swimmer: 0.1)")
    parser.add_argument("--steepness", type=float, default=20.0, help="steepness s (paper's Swimmer: 20)")
    parser.add_argument("--scale", type=float, default=1.0, help="scale kappa (paper's Swimmer: 1)")
    parser.add_argument("--random-episodes", type=int, default=3, help="episodes of a random policy to score")
    parser.add_argument("--seed", type=int, default=0, help="seed of rollouts and model initialisation")
    parser.add_argument(
        "--save-model", metavar="FILE", help="write the fitted model here (load with SimilarityModel.load)"
    )
    parser.add_argument(
        "--save-demos", metavar="FILE", help="write the full-rate demonstration here (.npz/.csv/.parquet)"
    )
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    # Fail on bad settings before any rollout or fit starts.
    try:
        mapping = RewardMapping(args.l_min, args.l_max, args.steepness, args.scale)
        for name in ("gap", "num_experts", "bottleneck", "epochs", "random_episodes"):
            if getattr(args, name) < 1:
                raise ValueError(f"--{name.replace('_', '-')} must be >= 1, got {getattr(args, name)}")
    except ValueError as err:
        print(f"error: {err}", file=sys.stderr)
        return 2

    print(f"1) recording the open-loop expert on {args.env} ...", flush=True)
    expert = rollout(args.env, OpenLoopOscillator(**SWIMMER_OSCILLATOR), episodes=1, seed=args.seed)
    print(f"   return {expert.returns[0]:.1f} over {len(expert.demos)} steps ({expert.seconds:.1f} s)")
    if args.save_demos:
        expert.demos.save(args.save_demos)
        print(f"   demonstration written to {args.save_demos}")

    train, held_out = split_held_out(expert.demos, args.gap, seed=args.seed)
    print(f"2) gap={args.gap}: {len(train)} training states, {len(held_out)} held-out expert states")

    print(
        f"3) fitting MixtureOfAutoencoders(num_experts={args.num_experts}, bottleneck={args.bottleneck}), "
        f"{args.epochs} epochs ...",
        flush=True,
    )
    model = MixtureOfAutoencoders(train.shape[1], num_experts=args.num_experts, bottleneck=args.bottleneck)
    model.fit(train, epochs=args.epochs, seed=args.seed, log_every=max(1, args.epochs // 4))
    print(f"   fitted in {model.fit_info['seconds']:.1f} s, final training loss {model.fit_info['final_loss']:.5f}")
    if args.save_model:
        model.save(args.save_model)
        print(f"   model written to {args.save_model}")

    print(f"4) scoring against {args.random_episodes} random-policy episode(s) with {mapping}")
    start = time.perf_counter()
    random_states = rollout(
        args.env, RandomPolicy(args.seed + 1), episodes=args.random_episodes, seed=args.seed + 1000
    ).demos.states
    sets = {"expert (train)": train, "expert (held out)": held_out, "random policy": random_states}
    print(f"\n   {'states':<18} {'n':>6} {'loss p5':>9} {'p50':>9} {'p95':>9} {'reward':>8} {'rewarded':>9}")
    for name, states in sets.items():
        losses = model.loss(states)
        rewards = mapping(losses)
        p5, p50, p95 = quantiles(losses)
        print(
            f"   {name:<18} {len(states):>6} {p5:>9.4f} {p50:>9.4f} {p95:>9.4f} {rewards.mean():>8.3f} "
            f"{(rewards >= REWARDED_SHARE * mapping.scale).mean():>8.1%}"
        )
    auc = roc_auc(model.loss(held_out), model.loss(random_states))
    print(f"   (rewarded: R_sim >= {REWARDED_SHARE:.0%} of the scale)")
    print(f"\n   separation of held-out expert vs random states: ROC AUC {auc:.3f} (1 = perfect, 0.5 = none)")
    print(
        f"   scored {sum(len(s) for s in sets.values())} states in {time.perf_counter() - start:.1f} s (incl. rollouts)"
    )
    return 0


if __name__ == "__main__":
    sys.exit(main())
