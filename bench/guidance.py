"""Where a sweep's trained agents stand against the similarity band: what guidance can still pay them.

    python bench/guidance.py SWEEP_DIR [--also DIR ...] [--episodes 3] [--random-episodes 3] [--no-write] [--note TEXT]
    python bench/guidance.py --config SWEEP_FILE [--env ENV ...] [--only LABEL ...] [--random-episodes 3] [--no-write]

The diagnosis of a reduced-table env whose verdict is "within": does the guided agent
still visit states the similarity model calls expert-like, or has it left the band [l_min, l_max]
where R_sim is paid? For every trial of the sweep (every arm, so ER-only agents are measured with
the same yardstick), the newest checkpoint's policy is rolled out with its mean action for
``--episodes`` episodes (env seeds 1000+), and its states are scored by the similarity reward that
the sweep's MoE-GUIDE trials trained with (restored from their checkpoints; a trial's own when it
has one, else the one all the env's MoE-GUIDE trials share -- the model is fitted with
``similarity_seed`` 0, so it is the same for every seed; the script checks that and says so when it
is not). ``--also DIR`` adds the trials of another sweep (or one trial directory) -- e.g. the ER-only arm
that ran in another sweep file -- scored with the same reward. Reference rows score the demonstrations
themselves (the states the model was fitted on, the
ones the gap held out), the demonstrations' postures with their velocity features set to 0 (held still)
or negated (run backwards) -- what the band pays for standing in a demonstrated pose, or moving
through it the wrong way, which a locomotion task's guidance should not reward as highly as the gait
(rows left out where ``rllib_moeguide.envs.reset.velocity_features`` does not know the env's layout) -- and a
uniform-random policy's states (the calibration's "not expert" set).

``--config SWEEP_FILE`` asks the same of a sweep file before any run: its MoE-GUIDE trials' similarity reward is
prepared as the sweep's driver would prepare it (the fit or the model cache, ``"auto"`` thresholds), and only the
reference rows are scored -- e.g. whether the band pays a demonstrated pose held still as much as the gait. Each arm
whose band differs (other demonstrations, gap, features, thresholds) gets its own section, scored on its own
demonstrations; ``--only LABEL`` keeps only those arms (before a run: ``--config`` mode only).

Columns:

* ``return`` / ``length``: the env's return and episode length of the mean-action policy;
* ``R_sim / step``: the similarity reward g(L(s)) of the visited states, before novelty and beta
  (what a fresh state earns at beta = 1);
* ``rewarded``: share of states with R_sim >= 1 % of the scale (calibration's rule);
  ``<= l_min``: share at the full reward;
* ``L / l_max`` p50 / p95: the loss of the visited states in units of the mapping's l_max
  (> 1: beyond the band, nothing paid);
* ``loss carried by``: the three observation features carrying the largest shares of the visited
  states' reconstruction error (names: ``rllib_moeguide.envs.observations``).

Writes the tables to bench/RESULTS.md (section ``guidance (<sweep name>: <envs>)``).
"""

from __future__ import annotations

import argparse
import glob
import os
import pickle
import sys

import numpy as np

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from results import add_note_option, checkpoint_config_state, newest_checkpoint, write_section  # noqa: E402


def _env_id(state: dict) -> str:
    return state.get("_pretrain_base_env") or state["env"]


def score(similarity, states: np.ndarray, names: list[str]) -> dict:
    """What ``similarity`` pays for ``states`` and which features carry their loss."""
    from rllib_moeguide.calibration import REWARDED_SHARE, dominant_features

    states = np.asarray(states, np.float32)
    losses = similarity.model.loss(states)
    rewards = similarity.mapping(losses)
    mapping = similarity.mapping
    top = dominant_features(similarity.model, states, states, top=3)
    return {
        "r_sim": float(np.mean(rewards)),
        "rewarded": float(np.mean(rewards >= REWARDED_SHARE * mapping.scale)),
        "full": float(np.mean(losses <= mapping.l_min)),
        "p50": float(np.quantile(losses, 0.5) / mapping.l_max),
        "p95": float(np.quantile(losses, 0.95) / mapping.l_max),
        "carried_by": ", ".join(f"{names[d['index']]} {d['share']:.0%}" for d in top),
    }


def _row(name: str, ret: str, length: str, s: dict) -> str:
    return (
        f"| {name} | {ret} | {length} | {s['r_sim']:.3f} | {s['rewarded']:.0%} | {s['full']:.0%} | "
        f"{s['p50']:.2f} | {s['p95']:.2f} | {s['carried_by']} |"
    )


HEADER = (
    "| states | return | length | R_sim / step | rewarded | <= l_min | L / l_max p50 | L / l_max p95 | loss "
    "carried by |\n"
    "|---|---:|---:|---:|---:|---:|---:|---:|---|"
)


def reference_rows(env_id: str, shared, demos, gap: int, names: list[str], random_episodes: int) -> list[str]:
    """The rows that need no trained agent: the demonstrations (fitted, held out, held still, run backwards), a
    random policy."""
    from rllib_moeguide.calibration import BACKWARDS_PROBE, STILL_PROBE, RandomPolicy, probe_states, split_held_out
    from rllib_moeguide.demos import Demonstrations, rollout
    from rllib_moeguide.envs.reset import velocity_features

    # What the model scores: the states, or frame-stacked (each with its change over frame_offset env steps).
    scored = Demonstrations(shared.episode_features(demos), demos.episode_lengths, source=demos.source)
    d = demos.obs_dim
    changes = slice(d, 2 * d) if shared.stacked else None
    fitted, held_out = split_held_out(scored, gap)
    rows = [
        _row(f"demonstration: fitted states ({len(fitted)})", "", "", score(shared, fitted, names)),
        _row(f"demonstration: held-out states ({len(held_out)})", "", "", score(shared, held_out, names)),
    ]
    velocities = velocity_features(env_id)
    if velocities is not None or changes is not None:
        probes = probe_states(scored.states, velocities, changes=changes)
        for name, states in (
            ("demonstration postures held still (velocities 0)", probes[STILL_PROBE]),
            ("demonstration postures run backwards (velocities negated)", probes[BACKWARDS_PROBE]),
        ):
            rows.append(_row(f"{name} ({len(states)})", "", "", score(shared, states, names)))
    print("\n".join(rows), flush=True)
    random = rollout(env_id, RandomPolicy(0), episodes=random_episodes, seed=1000)
    rows.append(
        _row(
            "uniform-random policy",
            f"{random.returns.mean():.1f}",
            f"{np.mean(random.demos.episode_lengths):.0f}",
            score(shared, shared.episode_features(random.demos), names),
        )
    )
    print(rows[-1], flush=True)
    return rows


def bands_of_sweep_file(path: str, envs: list[str], labels: list[str] | None = None) -> list[tuple]:
    """``(env, similarity reward, demos, gap, how many MoE-GUIDE trials, what they share, title)`` per band a sweep
    file's MoE-GUIDE trials train with: one per env and distinct prepared section (the arms that share it named in
    the title), only the arms ``labels`` names if given.

    Prepared as the sweep's driver would (:func:`rllib_moeguide.tune.prepare.prepare_trials`: the fit or the model
    cache, the ``"auto"`` thresholds) -- before any run.
    """
    from rllib_moeguide.intrinsic import SimilarityReward
    from rllib_moeguide.rllib.pieces import load_section_demos
    from rllib_moeguide.tune.cli import select_variants
    from rllib_moeguide.tune.prepare import model_cache_dir, prepare_trials
    from rllib_moeguide.tune.sweep import SweepError, load_sweep, validated_config

    spec = load_sweep(path)
    select_variants(spec, labels or None)  # an unknown label: SweepError naming the file's labels
    guided = [t for t in spec.trials if validated_config(t).method == "moe_guide"]
    known = sorted({str(validated_config(t).env) for t in guided})
    unknown = [env for env in envs if env not in known]
    if not guided or unknown:
        raise SweepError(
            f"{path}: "
            + (f"--env {unknown[0]!r}: no MoE-GUIDE trial runs on this env; " if unknown else "no MoE-GUIDE trial; ")
            + f"the MoE-GUIDE trials' envs: {known or 'none'}"
        )
    guided = [t for t in guided if not envs or validated_config(t).env in envs]
    cache = model_cache_dir()
    bands = []
    for env_id in sorted({validated_config(t).env for t in guided}):
        env_trials = [t for t in guided if validated_config(t).env == env_id]
        payloads = prepare_trials(env_trials, cache)
        for key in dict.fromkeys(t["prepared"] for t in env_trials):  # one band per prepared section, file order
            trials = [t for t in env_trials if t["prepared"] == key]
            arms = list(dict.fromkeys(t["label"] for t in trials))
            config = validated_config(trials[0])
            shared = SimilarityReward.from_state(pickle.loads(payloads[key])["similarity"])
            names = ", ".join(f"'{arm}'" for arm in arms)
            same = f"one similarity model for all of them ({'arm' if len(arms) == 1 else 'arms'} {names})"
            title = env_id if len(payloads) == 1 else f"{env_id}: {names}"
            bands.append((env_id, shared, load_section_demos(config), int(config.gap or 1), len(trials), same, title))
    return bands


def _parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument(
        "sweep", nargs="?", help="a sweep's directory (OUTPUT/NAME), with MoE-GUIDE trials that have checkpoints"
    )
    parser.add_argument(
        "--config",
        metavar="FILE",
        help="a sweep file instead of a run: only the reference rows, with the bands its MoE-GUIDE trials "
        "would train with (prepared as its driver would) -- before spending a run on them",
    )
    parser.add_argument("--env", action="append", default=[], help="with --config: only this env's trials; repeatable")
    parser.add_argument(
        "--only",
        action="append",
        default=[],
        metavar="LABEL",
        help="with --config: only the arm with this label (its band); repeatable",
    )
    parser.add_argument(
        "--also",
        action="append",
        default=[],
        metavar="DIR",
        help="another sweep's directory or one trial's, scored with SWEEP_DIR's similarity reward; repeatable",
    )
    parser.add_argument("--episodes", type=int, default=3, help="mean-action episodes per trial (env seeds 1000+)")
    parser.add_argument(
        "--random-episodes", type=int, default=3, help="episodes of the uniform-random reference policy"
    )
    parser.add_argument("--no-write", action="store_true", help="print only; leave bench/RESULTS.md alone")
    add_note_option(parser)
    return parser


def _check_args(parser: argparse.ArgumentParser, args) -> None:
    """Refuse contradictory or missing inputs before anything loads."""
    if args.episodes < 1 or args.random_episodes < 1:
        parser.error(f"--episodes and --random-episodes must be >= 1 (got {args.episodes}, {args.random_episodes})")
    if (args.sweep is None) == (args.config is None):
        parser.error("give a sweep directory or --config FILE (one of them)")
    if args.config is not None and args.also:
        parser.error("--also scores trained agents: it needs a sweep directory, not --config")
    if args.sweep is not None and args.env:
        parser.error("--env goes with --config (a sweep directory is reported env by env already)")
    if args.sweep is not None and args.only:
        parser.error("--only goes with --config (a sweep directory's trials are scored with the band they had)")
    if args.config is not None and not os.path.isfile(args.config):
        parser.error(f"--config {args.config!r} does not exist")
    for where, path in ([("sweep directory", args.sweep)] if args.sweep else []) + [("--also", d) for d in args.also]:
        if not os.path.isdir(path):
            parser.error(f"{where} {path!r} does not exist")


def _trials_of(parser: argparse.ArgumentParser, path: str) -> list:
    """(name, checkpoint, config state) of a sweep's trials, or of one trial."""
    dirs = (
        [path] if newest_checkpoint(path) else sorted(d for d in glob.glob(os.path.join(path, "*")) if os.path.isdir(d))
    )
    found = []
    for trial_dir in dirs:
        checkpoint = newest_checkpoint(trial_dir)
        if checkpoint is not None:
            found.append(
                (os.path.basename(trial_dir).split("_", 2)[-1], checkpoint, checkpoint_config_state(checkpoint))
            )
    if not found:
        parser.error(f"no trial of {path!r} has a checkpoint")
    return found


def _bands_of_trials(trials: list) -> list:
    """Per env with MoE-GUIDE trials: (env id, the similarity reward they trained with, demos, gap, how many, how
    their models relate)."""
    from rllib_moeguide.intrinsic import SimilarityReward

    bands = []
    for env_id in sorted({_env_id(state) for _, _, state in trials}):
        guided = [t for t in trials if _env_id(t[2]) == env_id and t[2].get("_similarity_state")]
        if not guided:
            print(f"{env_id}: no trial with a similarity model; skipped", flush=True)
            continue
        models = {pickle.dumps(t[2]["_similarity_state"]) for t in guided}
        state0 = guided[0][2]
        same = (
            "one similarity model shared by all of them (fitted with similarity_seed 0)"
            if len(models) == 1
            else f"{len(models)} different similarity models: each MoE-GUIDE trial is scored with its own, "
            "the others with the first's"
        )
        bands.append(
            (
                env_id,
                SimilarityReward.from_state(state0["_similarity_state"]),
                _demos_of(state0),
                int(state0.get("gap") or 1),
                len(guided),
                same,
                env_id,
            )
        )
    return bands


def _demos_of(state: dict):
    """The demonstrations a trial's similarity model was fitted on: given by value (a sweep trial whose driver
    prepared them), else loaded as its config says (``demos``, ``num_demos``, unobserved features), at full rate."""
    if state.get("_given_demos") is not None:
        return state["_given_demos"]
    from ray.rllib.algorithms.algorithm_config import AlgorithmConfig

    from rllib_moeguide.rllib.pieces import load_section_demos

    return load_section_demos(AlgorithmConfig.from_state(state))


def _env_section(band: tuple, scored: list, args) -> str:
    """One env's section: the mapping, the reference rows, a row per scored trial (each played and printed)."""
    from rllib_moeguide.demos import rollout
    from rllib_moeguide.demos.policy import CheckpointPolicy
    from rllib_moeguide.demos.stacking import stacked_names
    from rllib_moeguide.envs.observations import observation_names
    from rllib_moeguide.intrinsic import SimilarityReward

    env_id, shared, demos, gap, num_guided, same, title = band
    names = observation_names(env_id, demos.obs_dim)
    names = stacked_names(names) if shared.stacked else names
    m = shared.mapping
    stacked = f", frame-stacked states (offset {shared.frame_offset})" if shared.stacked else ""
    print(
        f"{title}: l_min {m.l_min:.4g}, l_max {m.l_max:.4g}, steepness {m.steepness:g}, scale {m.scale:g}{stacked}; "
        f"{num_guided} MoE-GUIDE trial(s), {same}",
        flush=True,
    )
    lines = [HEADER] + reference_rows(env_id, shared, demos, gap, names, args.random_episodes)
    for name, checkpoint, state in scored:
        similarity = (
            SimilarityReward.from_state(state["_similarity_state"]) if state.get("_similarity_state") else shared
        )
        run = rollout(env_id, CheckpointPolicy(checkpoint), episodes=args.episodes, seed=1000)
        lines.append(
            _row(
                f"{name} ({os.path.basename(checkpoint)})",
                f"{run.returns.mean():.1f}",
                f"{np.mean(run.demos.episode_lengths):.0f}",
                score(similarity, similarity.episode_features(run.demos), names),
            )
        )
        print(lines[-1], flush=True)
    return (
        f"### {title}\n\nMapping: l_min {m.l_min:.4g}, l_max {m.l_max:.4g}, steepness {m.steepness:g}, "
        f"scale {m.scale:g}{stacked}; {num_guided} MoE-GUIDE trial(s), {same}.\n\n" + "\n".join(lines)
    )


def _report_body(args, sweep_name: str, sections: list) -> str:
    extra = f" (and the trials of {', '.join(f'`{d}`' for d in args.also)})" if args.also else ""
    what = (
        f"Sweep file `{args.config}`, before a run: its MoE-GUIDE trials' similarity reward, prepared as "
        "its driver "
        f"would (fit or model cache, `auto` thresholds), scored on reference states only"
        if args.config
        else f"Sweep `{sweep_name}`{extra}: each trial's newest checkpoint, its policy's mean action, "
        f"{args.episodes} episode(s) "
        f"(env seeds 1000+), states scored by the similarity reward the env's MoE-GUIDE trials trained with"
    )
    return (
        f"{what} (R_sim before novelty and beta); reference rows: the demonstrations' states (fitted / held out by "
        f"the gap; all of them with the velocity features set to 0 or negated, where the layout is known) and "
        f"{args.random_episodes} uniform-random episodes. rewarded = R_sim >= 1 % of the scale; L / l_max > 1 = "
        "beyond the band, nothing paid.\n\n" + "\n\n".join(sections)
    )


def main() -> int:
    parser = _parser()
    args = parser.parse_args()
    _check_args(parser, args)

    from rllib_moeguide.rllib.quiet import quiet_libraries

    quiet_libraries()  # RLlib's routine notices, once per config it validates or module it builds
    if args.config is not None:
        from rllib_moeguide.tune.sweep import SweepError

        trials, also = [], []
        try:
            bands = bands_of_sweep_file(args.config, args.env, args.only)
        except SweepError as err:
            parser.error(str(err))
        sweep_name = os.path.splitext(os.path.basename(args.config))[0] + " before a run"
    else:
        trials = _trials_of(parser, args.sweep)
        also = [t for path in args.also for t in _trials_of(parser, path)]
        sweep_name = os.path.basename(os.path.normpath(args.sweep))
        bands = _bands_of_trials(trials)

    sections, envs_done = [], []
    for band in bands:
        scored = [t for t in trials + also if _env_id(t[2]) == band[0]]
        sections.append(_env_section(band, scored, args))
        envs_done.append(band[0])
    if not sections:
        parser.error(f"no env of {args.sweep!r} has a MoE-GUIDE trial with a similarity model")
    if not args.no_write:
        body = _report_body(args, sweep_name, sections)
        write_section(f"guidance ({sweep_name}: {', '.join(dict.fromkeys(envs_done))})", body, notes=args.note)
    return 0


if __name__ == "__main__":
    sys.exit(main())
