"""``python -m rllib_moeguide.demos``: generate demonstrations, search oscillator experts, inspect files.

Examples::

    python -m rllib_moeguide.demos generate --env Swimmer-v5 --source open-loop --episodes 1 --out swimmer.npz
    python -m rllib_moeguide.demos generate --env Hopper-v5 --source open-loop:hopper_params.json --episodes 4
      --out hopper.npz
    python -m rllib_moeguide.demos generate --env Hopper-v5 --source policy:/path/to/checkpoint --episodes 4
      --out hopper.npz
    python -m rllib_moeguide.demos generate --env rllib_moeguide/PointMaze_UMaze-v0 --source planner --episodes
      10 --out umaze.npz
    python -m rllib_moeguide.demos search --env Hopper-v5 --budget 180 --out hopper_params.json
    python -m rllib_moeguide.demos info swimmer.npz

Every generated file gets a provenance JSON beside it (``<out>.json``): source, seed,
mean +- std return, steps trained (policies), command line and date.
"""

from __future__ import annotations

import argparse
import json
import os
import shlex
import sys
from collections.abc import Sequence
from datetime import datetime, timezone

import numpy as np

from rllib_moeguide.demos.generate import rollout
from rllib_moeguide.demos.io import DEMO_EXTENSIONS, load_demos, read_provenance
from rllib_moeguide.demos.oscillator import SWIMMER_OSCILLATOR, OpenLoopOscillator
from rllib_moeguide.demos.shipped import shipped_oscillator_params
from rllib_moeguide.log import quiet_mujoco

SOURCES_HELP = (
    "open-loop (the shipped oscillator parameters for the env), open-loop:PARAMS.json (parameters from `search`), "
    "policy:CHECKPOINT (an RLlib checkpoint of this plugin's SAC; add --stochastic to sample actions), "
    "or planner (the point mazes' shortest-path waypoint planner with a PD controller; --noise adds action noise)"
)


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="python -m rllib_moeguide.demos", description=__doc__.split("\n\n")[0])
    sub = parser.add_subparsers(dest="command", required=True)

    gen = sub.add_parser(
        "generate",
        help="roll out an expert and write its states",
        formatter_class=argparse.ArgumentDefaultsHelpFormatter,
    )
    gen.add_argument("--env", required=True, help="Gymnasium env id, e.g. Hopper-v5")
    gen.add_argument("--source", required=True, help=SOURCES_HELP)
    gen.add_argument("--episodes", type=int, required=True, help="number of episodes to record")
    gen.add_argument("--out", required=True, help=f"output file ({', '.join(DEMO_EXTENSIONS)})")
    gen.add_argument("--seed", type=int, default=0, help="seed of the first episode (episode i uses seed+i)")
    gen.add_argument("--stochastic", action="store_true", help="policy source: sample actions instead of the mean")
    gen.add_argument("--noise", type=float, default=0.0, help="planner source: std of Gaussian action noise")
    gen.add_argument(
        "--max-steps", type=int, default=None, help="cut each episode after this many steps (default: the env's limit)"
    )
    gen.add_argument("--force", action="store_true", help="overwrite an existing output file")

    search = sub.add_parser(
        "search",
        help="black-box search of open-loop oscillator parameters",
        formatter_class=argparse.ArgumentDefaultsHelpFormatter,
    )
    search.add_argument("--env", required=True, help="Gymnasium MuJoCo env id")
    search.add_argument("--budget", type=float, default=180.0, help="seconds of search")
    search.add_argument("--episode-steps", type=int, default=1000, help="steps per evaluation episode")
    search.add_argument("--episodes-per-candidate", type=int, default=2, help="episodes averaged per candidate")
    search.add_argument(
        "--objective",
        choices=["return", "forward"],
        default="return",
        help="return: the env's return; forward: x progress of episodes that do not terminate early (Ant)",
    )
    search.add_argument(
        "--target-return",
        type=float,
        default=None,
        metavar="R",
        help="search for an imperfect expert instead: the oscillator whose mean return (or forward progress, "
        "per --objective) is closest to R",
    )
    search.add_argument(
        "--generations",
        type=int,
        default=None,
        metavar="N",
        help="also stop after N generations (reproducible whatever the machine's load; --budget is wall time)",
    )
    search.add_argument("--seed", type=int, default=0, help="search seed")
    search.add_argument("--out", required=True, help="JSON file for the best parameters")

    info = sub.add_parser("info", help="summarise a demonstration file")
    info.add_argument("path", help="demonstration file")
    return parser


def _error(message: str) -> int:
    print(f"error: {message}", file=sys.stderr)
    return 2


def main(argv: Sequence[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    quiet_mujoco()  # MuJoCo's warnings through logging: no MUJOCO_LOG.TXT in the user's directory
    try:
        if args.command == "generate":
            return _generate(args, argv)
        if args.command == "search":
            return _search(args, argv)
        demos = load_demos(args.path)
        print(demos.summary())
        _print_provenance(args.path)
        return 0
    except (ValueError, FileNotFoundError) as err:
        return _error(str(err))


#: Provenance fields ``info`` prints, in this order (any others follow).
_PROVENANCE_ORDER = (
    "env",
    "source",
    "parameters_from",
    "planner",
    "max_steps",
    "checkpoint",
    "deterministic",
    "steps_trained",
    "episodes",
    "seed",
    "states",
    "obs_dim",
    "return_mean",
    "return_std",
    "returns",
    "command",
    "date",
)


def _print_provenance(spec: str) -> None:
    record = read_provenance(spec)
    if record is None:
        print(
            "provenance: none (no readable <file>.json beside it; `python -m rllib_moeguide.demos generate` writes one)"
        )
        return
    print("provenance:")
    keys = [k for k in _PROVENANCE_ORDER if k in record] + sorted(k for k in record if k not in _PROVENANCE_ORDER)
    for key in keys:
        value = record[key]
        if key == "returns" and isinstance(value, list) and len(value) > 10:
            value = f"{value[:10]} ... ({len(value)} episodes)"
        elif isinstance(value, float):
            value = f"{value:.6g}"
        print(f"  {key}: {value}")


def _portable(path: str) -> str:
    """``path`` relative to the directory the command runs in (the repo, for the shipped files): provenance names no
    machine's absolute paths."""
    return os.path.relpath(path)


def _portable_arg(arg: str) -> str:
    """A command-line argument with an absolute path (``/x/y`` or ``policy:/x/y``) made relative, as
    :func:`_portable`."""
    prefix, _, rest = arg.rpartition(":") if arg.startswith("policy:") else ("", "", arg)
    return (prefix + ":" if prefix else "") + (_portable(rest) if os.path.isabs(rest) else rest)


def _controller(args):
    """(controller, provenance fields) for --source; validates before any rollout."""
    source = args.source
    if not np.isfinite(args.noise) or args.noise < 0:
        raise ValueError(f"--noise must be a finite number >= 0 (std of the planner's action noise), got {args.noise}")
    if args.noise != 0.0 and source != "planner":
        raise ValueError(f"--noise is for --source planner, not --source {source!r}")
    if source == "open-loop" or source.startswith("open-loop:"):
        if source == "open-loop":
            params = SWIMMER_OSCILLATOR if args.env.startswith("Swimmer") else shipped_oscillator_params(args.env)
            origin = "paper's Swimmer settings" if args.env.startswith("Swimmer") else "shipped search result"
        else:
            path = source.split(":", 1)[1]
            if not os.path.isfile(path):
                raise FileNotFoundError(f"--source {source!r}: parameter file {path!r} does not exist")
            with open(path) as handle:
                params = json.load(handle).get("params")
            if not isinstance(params, dict):
                raise ValueError(f"--source {source!r}: {path} has no 'params' object (write it with `search`)")
            origin = path
        return OpenLoopOscillator(**params), {
            "source": "open-loop",
            "oscillator": dict(params),
            "parameters_from": origin,
        }
    if source.startswith("policy:"):
        from rllib_moeguide.demos.policy import CheckpointPolicy

        policy = CheckpointPolicy(source.split(":", 1)[1], deterministic=not args.stochastic)
        training = dict(policy.training) if isinstance(policy.training, dict) else policy.training
        if isinstance(training, dict) and isinstance(training.get("log"), str):
            training["log"] = _portable(training["log"])
        return policy, {
            "source": "policy",
            "checkpoint": _portable(policy.path),
            "deterministic": not args.stochastic,
            "steps_trained": policy.steps_trained,
            "training": training,
            **({"snapshot": policy.snapshot} if policy.snapshot else {}),
        }
    if source == "planner":
        from rllib_moeguide.demos.planner import WaypointPlanner
        from rllib_moeguide.envs.maze import MAZE_ENVS

        if args.env not in MAZE_ENVS:
            raise ValueError(
                f"--source planner plans in the point mazes only ({sorted(MAZE_ENVS)}), not --env {args.env!r}"
            )
        planner = WaypointPlanner(noise=args.noise)
        return planner, {
            "source": "planner",
            "planner": {"kp": planner.kp, "kd": planner.kd, "reach": planner.reach, "noise": planner.noise},
        }
    raise ValueError(f"--source {source!r} is not one of: {SOURCES_HELP}")


def _generate(args, argv) -> int:
    if args.episodes < 1:
        return _error(f"--episodes must be >= 1, got {args.episodes}")
    if args.max_steps is not None and args.max_steps < 1:
        return _error(f"--max-steps must be >= 1, got {args.max_steps}")
    if os.path.splitext(args.out)[1].lower() not in DEMO_EXTENSIONS:
        return _error(f"--out {args.out!r}: the extension must be one of {list(DEMO_EXTENSIONS)}")
    if os.path.exists(args.out) and not args.force:
        return _error(f"--out {args.out!r} exists (use --force to overwrite)")
    controller, provenance = _controller(args)
    print(f"recording {args.episodes} episode(s) of {args.env} from {args.source} ...", flush=True)
    result = rollout(
        args.env,
        controller,
        episodes=args.episodes,
        seed=args.seed,
        max_steps=args.max_steps,
        progress=lambda i, ret: print(f"  episode {i + 1}/{args.episodes}: return {ret:.1f}", flush=True),
    )
    result.demos.save(args.out)
    provenance.update(
        env=args.env,
        episodes=args.episodes,
        seed=args.seed,
        **({"max_steps": args.max_steps} if args.max_steps is not None else {}),
        states=len(result.demos),
        obs_dim=result.demos.obs_dim,
        return_mean=float(np.mean(result.returns)),
        return_std=float(np.std(result.returns)),
        returns=[round(float(r), 2) for r in result.returns],
        command="python -m rllib_moeguide.demos "
        + " ".join(shlex.quote(_portable_arg(a)) for a in (argv if argv is not None else sys.argv[1:])),
        date=datetime.now(timezone.utc).isoformat(timespec="seconds"),
    )
    with open(args.out + ".json", "w") as handle:
        json.dump(provenance, handle, indent=2)
    print(
        f"wrote {args.out} ({len(result.demos)} states) and {args.out}.json: return "
        f"{provenance['return_mean']:.1f} +- {provenance['return_std']:.1f}"
    )
    return 0


def _search(args, argv) -> int:
    from rllib_moeguide.demos.search import search_oscillator

    if args.budget <= 0:
        return _error(f"--budget must be > 0 seconds, got {args.budget}")
    if args.generations is not None and args.generations < 1:
        return _error(f"--generations must be >= 1, got {args.generations}")
    if args.target_return is not None and not np.isfinite(args.target_return):
        return _error(f"--target-return must be a finite number, got {args.target_return}")
    goal = "" if args.target_return is None else f" closest to a return of {args.target_return:g}"
    limit = "" if args.generations is None else f" (at most {args.generations} generations)"
    score = "score" if args.target_return is not None else "best"
    print(f"searching oscillator parameters for {args.env}{goal} for {args.budget:.0f} s{limit} ...", flush=True)
    result = search_oscillator(
        args.env,
        budget_seconds=args.budget,
        episode_steps=args.episode_steps,
        episodes_per_candidate=args.episodes_per_candidate,
        objective=args.objective,
        seed=args.seed,
        target_return=args.target_return,
        max_generations=args.generations,
        progress=lambda g, best, mean: print(f"  generation {g:3d}: {score} {best:9.1f}  mean {mean:9.1f}", flush=True),
    )
    payload = {
        "env": args.env,
        "params": result.params,
        "best_return": result.best_return,
        "episode_steps": args.episode_steps,
        "episodes_per_candidate": args.episodes_per_candidate,
        "objective": args.objective,
        **({"target_return": args.target_return} if args.target_return is not None else {}),
        "generations": result.generations,
        "evaluations": result.evaluations,
        "seconds": round(result.seconds, 1),
        "seed": args.seed,
        "command": "python -m rllib_moeguide.demos "
        + " ".join(shlex.quote(_portable_arg(a)) for a in (argv if argv is not None else sys.argv[1:])),
        "date": datetime.now(timezone.utc).isoformat(timespec="seconds"),
    }
    with open(args.out, "w") as handle:
        json.dump(payload, handle, indent=2)
    which = "best" if args.target_return is None else f"closest to {args.target_return:g}:"
    print(
        f"{which} return {result.best_return:.1f} over {args.episode_steps} steps after {result.evaluations} "
        "evaluations "
        f"({result.generations} generations); wrote {args.out}"
    )
    return 0


if __name__ == "__main__":
    sys.exit(main())
