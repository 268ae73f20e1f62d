"""``python -m rllib_moeguide.tools.landscape``: look at the loss landscape over visited and demonstration states.

    python -m rllib_moeguide.tools.landscape --model swimmer.pt --demos shipped:Swimmer-v5 --env Swimmer-v5 \\
        --l-min 0.014 --l-max 0.7 [--policy CHECKPOINT] [--episodes 5] [--out inspect.png]

Projects demonstration states and states visited by a random policy (and, with
``--policy``, by a trained policy) onto the first two principal components of the
demonstrations (standardised with the model's normaliser), and draws two panels: colour =
similarity loss L(s) (log scale), and colour = reward g(L(s)). Regions where visited
states get reward far from any demonstration state, or demonstration states get none,
are the misclassifications the paper suggests inspecting to design better mappings.

A model of frame-stacked states (``frame_stack=True``: twice the demonstrations' width) scores each state with its
change over ``--frame-offset`` env steps; every set is stacked within its episodes before it is scored and projected.
"""

from __future__ import annotations

import argparse
import os
import sys
from collections.abc import Sequence

import numpy as np

from rllib_moeguide.calibration import REWARDED_SHARE, RandomPolicy
from rllib_moeguide.demos import load_demos, rollout
from rllib_moeguide.intrinsic import SimilarityReward
from rllib_moeguide.log import quiet_mujoco
from rllib_moeguide.rewards import MAPPING_KINDS, RewardMapping
from rllib_moeguide.similarity import SimilarityModel

__all__ = ["project", "main"]


def project(model: SimilarityModel, demos: np.ndarray, *others: np.ndarray) -> list[np.ndarray]:
    """2-D PCA coordinates (fitted on the standardised demonstrations) of each state set, NaN-free rows only."""
    mean = model.normalizer.mean.numpy()
    std = model.normalizer.std.numpy()

    def standardise(x: np.ndarray) -> np.ndarray:
        x = np.where(np.isnan(x), mean, x)
        return (x - mean) / std

    base = standardise(demos)
    centre = base.mean(axis=0)
    _, _, vt = np.linalg.svd(base - centre, full_matrices=False)
    axes = vt[:2].T if vt.shape[0] >= 2 else np.eye(base.shape[1], 2)
    return [(standardise(x) - centre) @ axes for x in (demos, *others)]


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="python -m rllib_moeguide.tools.landscape",
        description=__doc__.split("\n\n")[0],
        formatter_class=argparse.ArgumentDefaultsHelpFormatter,
    )
    parser.add_argument(
        "--model", required=True, help="a saved SimilarityModel (e.g. quickstart --save-model, or a model cache file)"
    )
    parser.add_argument("--demos", required=True, help="demonstrations (file, shipped:<env>, minari:<id>)")
    parser.add_argument("--env", required=True, help="env to roll out a random policy in")
    parser.add_argument("--policy", default=None, help="also show the states of this RLlib checkpoint's policy")
    parser.add_argument("--episodes", type=int, default=5, help="episodes per policy")
    parser.add_argument("--l-min", type=float, required=True)
    parser.add_argument("--l-max", type=float, required=True)
    parser.add_argument("--steepness", type=float, default=100.0)
    parser.add_argument("--scale", type=float, default=1.0)
    parser.add_argument("--mapping", choices=MAPPING_KINDS, default="exponential")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument(
        "--frame-offset",
        type=int,
        default=None,
        help="the model scores frame-stacked states (s_t, s_t - s_t-k) with this k (its frame_offset); needed when "
        "the model has twice the demonstrations' features",
    )
    parser.add_argument(
        "--out",
        default=os.path.join("results", "inspect", "landscape.png"),
        help="PNG to write (its directory is created)",
    )
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    quiet_mujoco()  # MuJoCo's warnings through logging: no MUJOCO_LOG.TXT in the user's directory
    try:
        if args.episodes < 1:
            raise ValueError(f"--episodes must be >= 1, got {args.episodes}")
        mapping = RewardMapping(args.l_min, args.l_max, args.steepness, args.scale, args.mapping)
        model = SimilarityModel.load(args.model)
        loaded = load_demos(args.demos)
        width = loaded.obs_dim * (1 if args.frame_offset is None else 2)
        if width != model.obs_dim:
            hint = (
                f"; a model of frame-stacked states has {2 * loaded.obs_dim}: give --frame-offset"
                if args.frame_offset is None and model.obs_dim == 2 * loaded.obs_dim
                else ""
            )
            raise ValueError(
                f"--demos have {width} features"
                + ("" if args.frame_offset is None else f" frame-stacked (--frame-offset {args.frame_offset})")
                + f", --model {model.obs_dim}{hint}"
            )
        similarity = SimilarityReward(model, mapping, args.frame_offset)
        demos = similarity.episode_features(loaded)
    except (ValueError, FileNotFoundError) as err:
        print(f"error: {err}", file=sys.stderr)
        return 2
    sets = {
        "random policy": similarity.episode_features(
            rollout(args.env, RandomPolicy(args.seed), episodes=args.episodes, seed=args.seed).demos
        )
    }
    if args.policy:
        from rllib_moeguide.demos.policy import CheckpointPolicy

        sets["policy"] = similarity.episode_features(
            rollout(args.env, CheckpointPolicy(args.policy), episodes=args.episodes, seed=args.seed).demos
        )
    coordinates = project(model, demos, *sets.values())
    losses = [model.loss(x) for x in (demos, *sets.values())]

    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.colors import LogNorm

    fig, axes = plt.subplots(1, 2, figsize=(12, 5))
    markers = ["*", "o", "^"]
    names = ["demonstrations", *sets]
    every = np.concatenate(losses)
    norm = LogNorm(vmin=max(every.min(), 1e-9), vmax=every.max())
    for ax, what in zip(axes, ("loss", "reward")):
        for xy, loss, name, marker in zip(coordinates, losses, names, markers):
            colour = loss if what == "loss" else mapping(loss)
            scatter = ax.scatter(
                xy[:, 0],
                xy[:, 1],
                c=colour,
                s=14 if name == "demonstrations" else 6,
                marker=marker,
                cmap="viridis_r" if what == "loss" else "viridis",
                norm=norm if what == "loss" else None,
                vmin=None if what == "loss" else 0.0,
                vmax=None if what == "loss" else args.scale,
                label=name,
                alpha=0.8,
                edgecolors="none",
            )
        fig.colorbar(scatter, ax=ax, label="L(s)" if what == "loss" else "g(L(s))")
        ax.set_title(f"{what} over states (PCA of standardised demonstrations)")
        ax.set_xlabel("PC 1")
        ax.set_ylabel("PC 2")
        ax.legend(fontsize=8, markerscale=2)
    fig.tight_layout()
    os.makedirs(os.path.dirname(os.path.abspath(args.out)), exist_ok=True)
    fig.savefig(args.out, dpi=110)
    plt.close(fig)
    for name, loss in zip(names, losses):
        rewarded = (mapping(loss) >= REWARDED_SHARE * mapping.scale).mean() if mapping.scale > 0 else 0.0
        print(
            f"{name:<16} {len(loss):>6} states  rewarded (R_sim >= {REWARDED_SHARE:.0%} of scale) "
            f"{rewarded:6.1%}  median loss {np.median(loss):.4g}"
        )
    print(f"wrote {args.out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
