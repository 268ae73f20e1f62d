"""``python -m rllib_moeguide.tools.calibrate``: choose L_min / L_max from data instead of by hand.

(``python -m rllib_moeguide.calibrate`` runs it too.) Whether the thresholds suit the
model decides whether guidance helps at all. This tool fits the similarity model as a run
would (or loads one), scores held-out demonstration states and the states of a random
policy (and, optionally, of a policy checkpoint) in the env, and suggests thresholds by
the quantile rule of :mod:`rllib_moeguide.calibration`. It reports how separable the sets
are (ROC AUC), the reward share each set would receive, and writes a histogram PNG with
both distributions and the suggested thresholds, and ``calibration.json``, under ``--out``.

It also scores **probe states** an agent could settle in instead of doing the task -- the
demonstrations' mean state, their poses with the joint velocities zeroed (MuJoCo envs), a
zero-action rollout -- and warns when the suggested mapping rewards them, with what holding
such a pose earns per episode (without novelty, with ``novelty="episodic"`` and ``"recent"``) against the
demonstrations' own return (from their provenance file); and the demonstrated poses with their velocities negated
(the motion run backwards), warning when the band pays them about as much as the demonstrations
(:data:`rllib_moeguide.calibration.DIRECTION_BLIND_SHARE`): then R_sim cannot tell the motion's direction.
"""

from __future__ import annotations

import argparse
import json
import os
import sys
from collections.abc import Sequence
from dataclasses import asdict

import numpy as np

from rllib_moeguide.calibration import (
    BACKWARDS_PROBE,
    DIRECTION_BLIND_SHARE,
    HELD_POSE_EVIDENCE,
    REWARDED_SHARE,
    STACKED_VELOCITIES_EVIDENCE,
    STILL_PROBE,
    Calibration,
    RandomPolicy,
    ZeroPolicy,
    dominant_features,
    observes_velocities,
    probe_states,
    score_probes,
    split_held_out,
    suggest_thresholds,
    with_observed_features,
)
from rllib_moeguide.checks import is_number
from rllib_moeguide.demos import load_demos, read_provenance, rollout
from rllib_moeguide.demos.aliasing import gap_aliasing
from rllib_moeguide.demos.stacking import stack_demos, stacked_names
from rllib_moeguide.envs.observations import feature_indices, observation_names
from rllib_moeguide.log import quiet_mujoco
from rllib_moeguide.rewards import RewardMapping
from rllib_moeguide.similarity import MixtureOfAutoencoders, SimilarityModel
from rllib_moeguide.similarity.sizing import AUTO_SIZE, choose_size

__all__ = ["main", "build_parser"]


def _histogram(path: str, held_out: np.ndarray, other: dict, calibration: Calibration) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    every = np.concatenate([held_out, *other.values()])
    low, high = max(every.min(), 1e-9), every.max() * 1.05
    bins = np.logspace(np.log10(low), np.log10(high), 60)
    fig, ax = plt.subplots(figsize=(7, 3.8))
    # Share of each set per (log-spaced) bin: comparable across sets of any size.
    ax.hist(
        held_out,
        bins=bins,
        alpha=0.6,
        weights=np.full(len(held_out), 1 / len(held_out)),
        label=f"held-out demonstration states (n={len(held_out)})",
    )
    for name, values in other.items():
        ax.hist(
            values,
            bins=bins,
            alpha=0.5,
            weights=np.full(len(values), 1 / len(values)),
            label=f"{name} (n={len(values)})",
        )
    ax.axvline(calibration.l_min, color="green", linestyle="--", label=f"suggested l_min {calibration.l_min:.3g}")
    ax.axvline(calibration.l_max, color="red", linestyle="--", label=f"suggested l_max {calibration.l_max:.3g}")
    ax.set_xscale("log")
    ax.set_xlabel("similarity-model loss L(s)")
    ax.set_ylabel("share of states")
    ax.set_title(f"loss separation: ROC AUC {calibration.auc:.3f}")
    ax.legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="python -m rllib_moeguide.tools.calibrate",
        description=__doc__.split("\n\n")[0],
        formatter_class=argparse.ArgumentDefaultsHelpFormatter,
    )
    parser.add_argument("--demos", required=True, help="demonstrations (file, shipped:<env>, minari:<id>) at full rate")
    parser.add_argument("--env", required=True, help="env whose random-policy states are the non-expert set")
    parser.add_argument("--episodes", type=int, default=10, help="random-policy episodes")
    parser.add_argument("--policy", default=None, help="also score states of this RLlib checkpoint's policy")
    parser.add_argument("--gap", type=int, default=5, help="fit on every gap-th state; the skipped ones are held out")
    parser.add_argument("--num-demos", type=int, default=None, help="use the first N episodes")
    parser.add_argument(
        "--unobserved-features",
        nargs="+",
        default=None,
        metavar="FEATURE",
        help="features the demonstrations were recorded without (names as rllib_moeguide.envs.observation_names "
        "gives them for --env, e.g. vx vz, or indices): left out of every loss, as .moe_guide(unobserved_features=...)",
    )
    parser.add_argument(
        "--unobserved-fraction",
        type=float,
        default=0.0,
        help="each other feature also missing from this share of the demonstration states (seeded by --seed)",
    )
    parser.add_argument("--model", default=None, help="a saved SimilarityModel to use instead of fitting")
    parser.add_argument(
        "--frame-stack",
        action="store_true",
        help="score each state with its change over --frame-offset env steps, (s_t, s_t - s_t-k), as "
        ".moe_guide(frame_stack=True): what tells a pose held still or run backwards from the gait when the "
        "demonstrations lack velocities",
    )
    parser.add_argument("--frame-offset", type=int, default=1, help="k of --frame-stack, in env steps")
    parser.add_argument(
        "--num-experts", type=_size, default=2, help="experts of the mixture, or 'auto' (sized by held-out loss)"
    )
    parser.add_argument("--bottleneck", type=_size, default=4, help="code width, or 'auto' (sized by held-out loss)")
    parser.add_argument("--hidden", type=int, nargs="+", default=[32])
    parser.add_argument("--epochs", type=int, default=3000)
    parser.add_argument(
        "--min-quantile", type=float, default=0.95, help="l_min = this quantile of held-out demo losses"
    )
    parser.add_argument("--max-quantile", type=float, default=0.5, help="l_max = this quantile of random-state losses")
    parser.add_argument("--steepness", type=float, default=100.0, help="s used to report the rewarded shares")
    parser.add_argument(
        "--scale", type=float, default=1.0, help="kappa used to report rewards and what a pose earns per episode"
    )
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument(
        "--out", default=os.path.join("results", "calibration"), help="directory for histogram.png and calibration.json"
    )
    return parser


def _size(value: str):
    """``--num-experts`` / ``--bottleneck``: an integer >= 1 or ``auto``."""
    if value == AUTO_SIZE:
        return value
    try:
        number = int(value)
    except ValueError:
        number = 0
    if number < 1:
        raise argparse.ArgumentTypeError(f"must be an integer >= 1 or {AUTO_SIZE!r}, got {value!r}")
    return number


def _check_env(env_id: str) -> None:
    import gymnasium as gym

    import rllib_moeguide.envs  # noqa: F401  (registers the rllib_moeguide/Sparse* ids)

    try:
        gym.spec(env_id)
    except gym.error.Error as err:
        raise ValueError(f"--env {env_id!r}: not a registered Gymnasium env ({err})") from None


def _probes(args, demos) -> tuple[dict, int | None, float | None]:
    """Probe states (demo mean, demo poses held still, a zero-action rollout), the env's episode length, the
    demos' return."""
    import gymnasium as gym

    from rllib_moeguide.envs.reset import velocity_features

    d = demos.obs_dim
    scored = _features(args, demos)
    probes = probe_states(scored, velocity_features(args.env), changes=slice(d, 2 * d) if args.frame_stack else None)
    probes["zero-action rollout"] = _features(
        args, rollout(args.env, ZeroPolicy(), episodes=1, seed=args.seed + 2).demos
    )
    episode_length = gym.spec(args.env).max_episode_steps
    record = read_provenance(args.demos) or {}
    demo_return = (
        float(record["return_mean"]) if is_number(record.get("return_mean")) else None
    )  # None: the comparison is left out
    return probes, episode_length, demo_return


#: A rewarded probe is warned about when holding it pays at least this share of the demonstrations' return per episode
#: (when both are known; otherwise whenever it is rewarded).
MATERIAL_SHARE = 0.05


def _print_probes(
    rows: list,
    mapping: RewardMapping,
    episode_length: int | None,
    demo_return: float | None,
    held_out_pay: float,
    stacked: bool = False,
    frame_offset: int = 1,
) -> None:
    """The probes' table, then a warning per probe that pays: holding it (the poses) or, for the motion run
    backwards, paying it about as much as held-out demonstration states (``held_out_pay``: their mean R_sim)."""
    print(
        f"\n{'probe (degenerate states)':<32} {'n':>6} {'loss p50':>10} {'R_sim mean':>11} {'rewarded':>9}"
        + ("  R_sim per episode held (novelty episodic / recent)" if episode_length else "")
    )
    for row in rows:
        held = (
            f"  {row['pose_episode_r_sim']:.1f} ({row['pose_episode_r_sim_novelty']:.1f} / "
            f"{row['pose_episode_r_sim_recent']:.1f})"
            if "pose_episode_r_sim" in row and row["name"] != BACKWARDS_PROBE  # a motion, not a pose to hold
            else ""
        )
        print(
            f"{row['name']:<32} {row['n']:>6} {row['loss_p50']:>10.4g} {row['reward_mean']:>11.4g} "
            f"{row['rewarded']:>9.1%}{held}"
        )
    for row in rows:
        if row["name"] == BACKWARDS_PROBE:
            if held_out_pay > 0 and row["reward_mean"] >= DIRECTION_BLIND_SHARE * held_out_pay:
                print(
                    f"warning: {row['name']}: the band pays the demonstrated motion run backwards "
                    f"{row['reward_mean'] / held_out_pay:.0%} of what it pays held-out demonstration states "
                    f"(warned from {DIRECTION_BLIND_SHARE:.0%}), so R_sim does not tell the motion's direction -- "
                    "typical of demonstrations without their velocities or with very few states, or of states "
                    "whose loss the positions carry (a maze); the extrinsic reward alone has to (on HalfCheetah such "
                    "bands lost the default's lead: bench/ablations)."
                    + (
                        ""
                        if stacked
                        else " Try --frame-stack (.moe_guide(frame_stack=True)): each state scored with its change "
                        "over frame_offset env steps, which a pose run backwards does not share."
                    )
                )
            continue
        if row["rewarded"] <= 0:
            continue
        held = row.get("pose_episode_r_sim") if episode_length else None
        comparable = held is not None and demo_return is not None and demo_return > 0
        if comparable and held < MATERIAL_SHARE * demo_return:
            continue  # rewarded, but holding it pays a negligible share of what the task pays: no warning
        share = (
            f", {held / demo_return:.0%} of the demonstrations' return of {demo_return:.1f} per episode"
            if comparable
            else ""
        )
        earns = (
            f": holding it earns up to ~{held:.1f} R_sim per {episode_length}-step episode{share}"
            if held is not None
            else ""
        )
        print(
            f"warning: {row['name']} is rewarded ({row['rewarded']:.0%} of them get >= {REWARDED_SHARE:.0%} of "
            f"scale {mapping.scale:g}){earns}. "
            "An agent may hold such a pose instead of doing the task: lower l_max below its loss, or decay "
            "R_sim per region "
            "(.moe_guide(novelty='episodic' or 'recent'); the columns in brackets)."
            + (
                f" A stacked band that pays a held pose: a single change over {frame_offset} env step(s) may be too "
                f"small to tell it from the gait; try --frame-offset {frame_offset + 1} (.moe_guide(frame_offset="
                f"{frame_offset + 1})) -- {HELD_POSE_EVIDENCE}."
                if stacked and row["name"] == STILL_PROBE
                else ""
            )
        )


def _warn_stacked_velocities(env_id: str, demos) -> None:
    """Stacking demonstrations that observe the env's velocity features: said before the fit (issue 59's M2)."""
    from rllib_moeguide.envs.reset import velocity_features

    if observes_velocities(velocity_features(env_id), demos.unobserved):
        print(
            "warning: --frame-stack on demonstrations that observe the velocities: the change over frame_offset env "
            f"steps adds nothing they do not tell, and the stacked band is looser ({STACKED_VELOCITIES_EVIDENCE}); "
            "without --frame-stack the band scores plain states (the default)",
            flush=True,
        )


def _prepared(args) -> tuple:
    """Check the arguments, load (and hide features of) the demonstrations, fit or load the model: (demos, held-out
    states, model). Raises ValueError / FileNotFoundError naming the bad option."""
    if args.episodes < 1:
        raise ValueError(f"--episodes must be >= 1, got {args.episodes}")
    if args.gap < 1:
        raise ValueError(f"--gap must be >= 1, got {args.gap}")
    for name in ("min_quantile", "max_quantile"):
        if not 0 < getattr(args, name) < 1:
            raise ValueError(f"--{name.replace('_', '-')} must be in (0, 1), got {getattr(args, name)}")
    if not 0 <= args.unobserved_fraction < 1:
        raise ValueError(f"--unobserved-fraction must be in [0, 1), got {args.unobserved_fraction}")
    if args.model and (args.unobserved_features or args.unobserved_fraction):
        raise ValueError(
            "--unobserved-features / --unobserved-fraction hide features of the demonstrations a model is fitted "
            "on; the --model given is fitted already"
        )
    _check_env(args.env)  # before the minutes of fitting
    demos = load_demos(args.demos, num_demos=args.num_demos)
    if args.unobserved_features or args.unobserved_fraction:
        hidden = feature_indices(
            [int(f) if f.lstrip("-").isdigit() else f for f in args.unobserved_features or []],
            args.env,
            demos.obs_dim,
            what="--unobserved-features",
        )
        demos = demos.hide(hidden, args.unobserved_fraction, seed=args.seed)
    if args.frame_offset != 1 and not args.frame_stack:
        raise ValueError(f"--frame-offset {args.frame_offset} is the k of --frame-stack: add --frame-stack")
    if args.model and AUTO_SIZE in (args.num_experts, args.bottleneck):
        raise ValueError("--num-experts / --bottleneck auto size a model to fit; the --model given is fitted already")
    scored = stack_demos(demos, args.frame_offset) if args.frame_stack else demos  # ValueError names frame_offset
    if args.frame_stack:
        _warn_stacked_velocities(args.env, demos)
    train, held_out = split_held_out(scored, args.gap, args.seed)
    held_out = with_observed_features(held_out, scored.unobserved)
    if args.model:
        model = SimilarityModel.load(args.model)
    else:

        def make(num_experts: int, bottleneck: int) -> MixtureOfAutoencoders:
            return MixtureOfAutoencoders(
                scored.obs_dim, num_experts=num_experts, bottleneck=bottleneck, hidden=tuple(args.hidden)
            )

        def fit(model: MixtureOfAutoencoders) -> MixtureOfAutoencoders:
            print(f"fitting {model.extra_repr()} on {len(train)} states ({args.epochs} epochs) ...", flush=True)
            return model.fit(train, epochs=args.epochs, seed=args.seed, unobserved_features=scored.unobserved or None)

        if AUTO_SIZE in (args.num_experts, args.bottleneck):
            choice = choose_size(
                make, fit, held_out, num_experts=args.num_experts, bottleneck=args.bottleneck, width=scored.obs_dim
            )
            print(choice.summary(), flush=True)
            model = choice.model
        else:
            model = fit(make(args.num_experts, args.bottleneck))
    if model.obs_dim != scored.obs_dim:
        stacked = " frame-stacked (--frame-stack)" if args.frame_stack else ""
        hint = (
            "; it scores frame-stacked states: add --frame-stack"
            if not args.frame_stack and model.obs_dim == 2 * demos.obs_dim
            else ""
        )
        raise ValueError(f"--model has {model.obs_dim} features, the demonstrations{stacked} {scored.obs_dim}{hint}")
    return demos, held_out, model


def _features(args, demos) -> np.ndarray:
    """What the model scores for every state of ``demos`` (whole episodes): the states, or frame-stacked."""
    return stack_demos(demos, args.frame_offset, check=False).states if args.frame_stack else demos.states


def _print_separation(held_out_losses, other_losses: dict, calibration, dominant: list) -> None:
    """The loss quantiles per state set, the separation, what is rewarded and which features carry the loss."""
    print(f"\n{'states':<28} {'n':>7} {'p5':>10} {'p50':>10} {'p95':>10}")
    rows = {"held-out demonstration": held_out_losses, **other_losses}
    for name, losses in rows.items():
        p5, p50, p95 = np.quantile(losses, (0.05, 0.5, 0.95))
        print(f"{name:<28} {len(losses):>7} {p5:>10.4g} {p50:>10.4g} {p95:>10.4g}")
    print(f"\nseparation (ROC AUC, held-out demo vs random): {calibration.auc:.3f}")
    if (warning := calibration.warning()) is not None:
        print(f"warning: {warning}")
    print(
        f"rewarded (R_sim >= {REWARDED_SHARE:.0%} of scale): held-out demo "
        f"{calibration.held_out_rewarded:.1%}, random {calibration.other_rewarded:.1%}"
    )
    print(
        "random-policy states' loss by feature (share of the squared error; demo std in the feature's units): "
        + ", ".join(f"[{d['index']}] {d['name']} {d['share']:.1%} (std {d['demo_std']:.3g})" for d in dominant)
    )
    if sum(d["share"] for d in dominant[:3]) > 0.5:
        print(
            f"note: {len(dominant[:3])} features carry most of the loss: states count as dissimilar mainly "
            "through them. If the "
            "demonstrations barely vary there (small std), any deviation dominates and the reward asks above all for "
            "matching those features; demonstrations that vary there (another expert, more episodes) change that."
        )


def main(argv: Sequence[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    quiet_mujoco()  # MuJoCo's warnings through logging: no MUJOCO_LOG.TXT in the user's directory
    try:
        demos, held_out, model = _prepared(args)
    except (ValueError, FileNotFoundError) as err:
        print(f"error: {err}", file=sys.stderr)
        return 2
    print(f"rolling out {args.episodes} random-policy episode(s) of {args.env} ...", flush=True)
    others = {
        "random policy": _features(
            args, rollout(args.env, RandomPolicy(args.seed), episodes=args.episodes, seed=args.seed + 1).demos
        )
    }
    if args.policy:
        from rllib_moeguide.demos.policy import CheckpointPolicy

        others["policy"] = _features(
            args, rollout(args.env, CheckpointPolicy(args.policy), episodes=args.episodes, seed=args.seed + 1).demos
        )
    held_out_losses = model.loss(held_out)
    other_losses = {name: model.loss(states) for name, states in others.items()}
    calibration = suggest_thresholds(
        held_out_losses,
        other_losses["random policy"],
        min_quantile=args.min_quantile,
        max_quantile=args.max_quantile,
        steepness=args.steepness,
    )
    dominant = dominant_features(model, others["random policy"], _features(args, demos))
    names = observation_names(args.env, demos.obs_dim)
    names = stacked_names(names) if args.frame_stack else names
    for feature in dominant:
        feature["name"] = names[feature["index"]]
    probes, episode_length, demo_return = _probes(args, demos)
    mapping = RewardMapping(calibration.l_min, calibration.l_max, steepness=args.steepness, scale=args.scale)
    probe_rows = score_probes(model, mapping, probes, episode_length)
    os.makedirs(args.out, exist_ok=True)
    _histogram(os.path.join(args.out, "histogram.png"), held_out_losses, other_losses, calibration)
    with open(os.path.join(args.out, "calibration.json"), "w") as handle:
        json.dump(
            {
                **asdict(calibration),
                "demos": args.demos,
                "env": args.env,
                "gap": args.gap,
                "frame_offset": args.frame_offset if args.frame_stack else None,
                "model": model.hparams(),
                "dominant_features": dominant,
                "probes": probe_rows,
                "episode_length": episode_length,
                "demo_return_mean": demo_return,
            },
            handle,
            indent=2,
        )

    _print_separation(held_out_losses, other_losses, calibration, dominant)
    _print_probes(
        probe_rows,
        mapping,
        episode_length,
        demo_return,
        float(np.mean(mapping(held_out_losses))),
        args.frame_stack,
        args.frame_offset,
    )
    from rllib_moeguide.envs.reset import velocity_features

    aliasing = gap_aliasing(
        demos, args.gap, args.frame_offset if args.frame_stack else None, velocities=velocity_features(args.env)
    )
    if aliasing is not None:
        print(f"warning: {aliasing}")
    print("\nsuggested mapping (.moe_guide(...) / sweep file):")
    print(f"  l_min: {calibration.l_min:.6g}\n  l_max: {calibration.l_max:.6g}")
    print(f"\nwrote {os.path.join(args.out, 'histogram.png')} and calibration.json")
    return 0


if __name__ == "__main__":
    sys.exit(main())
