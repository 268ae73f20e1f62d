"""``python -m rllib_moeguide.tune --config FILE``: run a sweep file with Ray Tune.

    python -m rllib_moeguide.tune --config tune_configs/quickstart.yaml
    python -m rllib_moeguide.tune --config tune_configs/perfect.yaml --budget 0.05 --dry-run
    python -m rllib_moeguide.tune --config tune_configs/perfect.yaml --address auto --output results/
    python -m rllib_moeguide.tune --config tune_configs/repro_sparse.yaml --only ER-only --only "MoE-GUIDE (calibrated)"

The file is validated and expanded before Ray starts (see :mod:`rllib_moeguide.tune.sweep`).
Each trial is one ``MoEGuide`` algorithm; Tune prints progress (env, method, setting,
env steps, extrinsic return, beta) and a summary table at the end; the tables and
figures are written by :mod:`rllib_moeguide.tune.report` under ``OUTPUT/NAME/``.
Similarity models are fitted once per distinct (demonstrations, gap, num_demos, model
settings) and cached in ``OUTPUT/model_cache/`` (shared by trials that differ only in
seed, decay, method, ...). Trials with ``fast_path: {compile: true}`` share torch's compiled
kernels through ``OUTPUT/torch_compile_cache/`` (``TORCHINDUCTOR_CACHE_DIR``, unless already set).
"""

from __future__ import annotations

import argparse
import os
import sys
from collections.abc import Sequence

from rllib_moeguide.rllib.quiet import quiet_libraries
from rllib_moeguide.tune.disk import OVERRIDE_FLAG, check_space, used_bytes
from rllib_moeguide.tune.disk import estimate as disk_estimate

# _trial_name: Tune pickles the name creator by reference (rllib_moeguide.tune.cli._trial_name) into the tuner.pkl of
# every sweep started before the runner left this module; `--resume` of those sweeps finds it here.
from rllib_moeguide.tune.runner import _trial_name, run  # noqa: F401
from rllib_moeguide.tune.storage import is_uri
from rllib_moeguide.tune.sweep import SweepError, load_sweep, rescale_schedules, set_cpus_per_trial, trial_label

__all__ = ["main", "run"]

#: Planning rates for --dry-run's cost estimate, in env steps per second and CPU core: what the shipped sweeps made on
#: the 2-core boxes this package is developed on -- fast-path SAC with 2 x 256 nets, one update per env step (the
#: reduced-budget reproductions of bench/RESULTS.md), and PPO as tune_configs/ppo.yaml runs it (its section "PPO with
#: and without MoE-GUIDE"; bench/ppo_throughput.py for one trial alone). Estimates for planning, not measurements of
#: the machine at hand.
STEPS_PER_CORE_SECOND = 45
PPO_STEPS_PER_CORE_SECOND = 310
#: Env steps per core-second by a sweep file's ``algorithm:``, and what the figure is.
RATES = {
    "sac": (
        STEPS_PER_CORE_SECOND,
        "measured: 9 fast-path SAC trials together made ~90 env steps/s on a 2-core box, 2x256 nets, "
        "one update per env step; more cores or smaller nets go faster",
    ),
    "ppo": (
        PPO_STEPS_PER_CORE_SECOND,
        "measured: tune_configs/ppo.yaml's 12 PPO trials, 6 at once on a 2-core box, made ~620 env "
        "steps/s together (2048-step batches, 10 epochs of 64, 2x64 nets)",
    ),
}


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="python -m rllib_moeguide.tune",
        description=__doc__.split("\n\n")[0],
        formatter_class=argparse.ArgumentDefaultsHelpFormatter,
    )
    parser.add_argument("--config", required=True, help="sweep YAML file (see tune_configs/)")
    parser.add_argument(
        "--output",
        default="results",
        help="output directory (Tune storage, tables, figures, model cache), or a filesystem URI Tune accepts "
        "(s3://, gs://, hdfs://, file://; the model cache is then ~/.cache/rllib_moeguide/model_cache)",
    )
    parser.add_argument(
        "--address",
        default=None,
        help="connect to an existing Ray cluster (e.g. 'auto' or host:port); default: start a local Ray",
    )
    parser.add_argument(
        "--resume", action="store_true", help="continue an interrupted sweep in OUTPUT/NAME (finished trials are kept)"
    )
    parser.add_argument(
        "--budget",
        type=float,
        default=1.0,
        help="fraction F of the file's stop_env_steps per trial (e.g. 0.05 on one machine); the step-based schedules "
        "follow, so the run ends where the full one would: decay -> decay**(1/F), pretrain_steps -> pretrain_steps*F",
    )
    parser.add_argument(
        "--budget-steps-only",
        action="store_true",
        help="with --budget, scale stop_env_steps only and keep decay and pretrain_steps as the file gives them",
    )
    parser.add_argument(
        "--max-concurrent",
        type=int,
        default=None,
        help="trials at once (default: the file's max_concurrent, else Tune's)",
    )
    parser.add_argument(
        "--cpus-per-trial",
        type=float,
        default=None,
        metavar="N",
        help="CPUs per trial instead of the file's request; torch uses floor(N) threads in it (e.g. 2 for one long "
        "trial alone on a 2-core machine; only resources change, not the run)",
    )
    parser.add_argument(
        "--seeds",
        type=int,
        nargs="+",
        metavar="SEED",
        default=None,
        help="run these seeds instead of the file's seeds (e.g. fresh ones, to confirm a result on seeds it "
        "was not tuned on)",
    )
    parser.add_argument(
        "--only",
        action="append",
        metavar="LABEL",
        default=None,
        help="run only the variants with this label (repeat for several; labels as --dry-run lists them)",
    )
    parser.add_argument(
        "--env",
        action="append",
        metavar="ID",
        default=None,
        dest="envs",
        help="run only the trials on this env (repeat for several; env ids as --dry-run lists them)",
    )
    parser.add_argument("--dry-run", action="store_true", help="print the expanded trial list and exit")
    parser.add_argument(
        OVERRIDE_FLAG,
        action="store_true",
        help="start even when the output's filesystem has less free space than the sweep is estimated to write "
        "(the estimate: --dry-run's disk line)",
    )
    parser.add_argument(
        "--verbose",
        action="store_true",
        help="also show Ray's, Tune's and RLlib's routine log lines and deprecation warnings",
    )
    return parser


def select_variants(spec, labels: Sequence[str] | None) -> None:
    """Keep only ``spec``'s trials whose variant label is in ``labels`` (``None``: all).

    Raises:
        SweepError: a label no variant of the file has (the allowed labels are listed).
    """
    if labels is None:
        return
    known = list(dict.fromkeys(trial["label"] for trial in spec.trials))
    unknown = [label for label in labels if label not in known]
    if unknown:
        raise SweepError(f"{spec.path}: --only {unknown[0]!r}: no variant has this label; the file's labels: {known}")
    spec.trials = [trial for trial in spec.trials if trial["label"] in labels]


def select_envs(spec, envs: Sequence[str] | None) -> None:
    """Keep only ``spec``'s trials on an env in ``envs`` (``None``: all).

    Raises:
        SweepError: an env no trial runs on (the file's envs are listed), or no trial left with ``--only``.
    """
    if envs is None:
        return
    known = list(dict.fromkeys(str(trial["sections"].get("environment", {}).get("env")) for trial in spec.trials))
    unknown = [env for env in envs if env not in known]
    if unknown:
        raise SweepError(f"{spec.path}: --env {unknown[0]!r}: no trial runs on this env; the trials' envs: {known}")
    spec.trials = [trial for trial in spec.trials if str(trial["sections"].get("environment", {}).get("env")) in envs]


def main(argv: Sequence[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    if not args.verbose:
        quiet_libraries()  # before the sweep file's configs are validated (RLlib warns on each)
    if (error := _bad_flag(args)) is not None:
        print(f"error: {error}", file=sys.stderr)
        return 2
    try:
        spec = load_sweep(args.config, seeds=args.seeds)
        select_variants(spec, args.only)
        select_envs(spec, args.envs)
        rescaled = rescale_schedules(spec, 1.0 if args.budget_steps_only else args.budget)
        cpus_before = set_cpus_per_trial(spec, args.cpus_per_trial) if args.cpus_per_trial is not None else None
    except SweepError as err:
        print(f"error: {err}", file=sys.stderr)
        return 2
    output = args.output if is_uri(args.output) else os.path.abspath(args.output)
    if not is_uri(output) and os.path.exists(output) and not os.path.isdir(output):
        print(f"error: --output {args.output!r} is a file; give a directory (created if missing)", file=sys.stderr)
        return 2
    stop = spec.scaled_stop(args.budget)
    print(
        f"{spec.name}: {len(spec.trials)} trial(s), {stop} env steps each"
        + (f" -- {spec.description}" if spec.description else "")
    )
    if args.seeds is not None:
        print(f"--seeds {' '.join(map(str, args.seeds))}: these seeds instead of the file's")
    if args.envs is not None:
        print(
            f"--env {' --env '.join(args.envs)}: only the trials on "
            f"{'these envs' if len(args.envs) > 1 else 'this env'}"
        )
    if args.budget != 1:
        print(
            f"--budget {args.budget:g}: "
            + (
                "decay and pretrain_steps as the file gives them (--budget-steps-only)"
                if args.budget_steps_only
                else "decay -> decay**(1/F) and pretrain_steps -> pretrain_steps*F, so the schedules end where "
                "the full run's would"
            )
        )
    if cpus_before is not None:
        print(
            f"--cpus-per-trial {args.cpus_per_trial:g}: each trial asks {args.cpus_per_trial:g} CPUs (the file: "
            f"{', '.join(f'{c:g}' for c in sorted(set(cpus_before)))}) and runs torch with "
            f"{max(1, int(args.cpus_per_trial))} thread(s)"
        )
    for i, (trial, changed) in enumerate(zip(spec.trials, rescaled)):
        env = trial["sections"].get("environment", {}).get("env")
        seed = trial["sections"].get("debugging", {}).get("seed")
        schedule = "".join(f"  {key} {old:g}->{new:.9g}" for key, (old, new) in changed.items())
        print(f"  [{i:3d}] env={env}  {trial_label(trial)}  seed={seed}{schedule}{_resolved_defaults(trial)}")
    total = stop * len(spec.trials)
    rate, measured = RATES[spec.algorithm]
    print(
        f"cost: {len(spec.trials)} trial(s) x {stop} env steps = {total:,} env steps, about {total / rate / 3600:,.1f} "
        f"core-hours at ~{rate} env steps/s per core ({measured})"
    )
    needed = disk_estimate(spec, stop)
    print(f"disk: {needed.line()}")
    if args.dry_run:
        return 0
    if not is_uri(output):
        already = used_bytes(os.path.join(output, spec.name)) if args.resume else 0
        refusal, warning = check_space(output, needed, already)
        if refusal is not None and not args.ignore_disk_space:
            print(f"error: {refusal}", file=sys.stderr)
            return 2
        if refusal is not None or warning is not None:
            print(f"warning: {refusal or warning}" + (f" ({OVERRIDE_FLAG})" if refusal else ""), file=sys.stderr)
    return run(
        spec,
        output=output,
        stop=stop,
        address=args.address,
        resume=args.resume,
        max_concurrent=args.max_concurrent or spec.max_concurrent,
        checkpoint_bytes=needed.checkpoint_bytes,
    )


def _bad_flag(args) -> str | None:
    """What is wrong with the numeric flags (None: nothing), checked before the sweep file is read."""
    if not 0 < args.budget <= 1000:
        return f"--budget must be in (0, 1000], got {args.budget}"
    if args.max_concurrent is not None and args.max_concurrent < 1:
        return f"--max-concurrent must be >= 1, got {args.max_concurrent}"
    if args.cpus_per_trial is not None and not args.cpus_per_trial > 0:
        return f"--cpus-per-trial must be > 0, got {args.cpus_per_trial:g}"
    if args.seeds is not None and (len(set(args.seeds)) != len(args.seeds) or min(args.seeds) < 0):
        return f"--seeds must be distinct integers >= 0, got {' '.join(map(str, args.seeds))}"
    return None


def _resolved_defaults(trial) -> str:
    """What a trial's ``"auto"`` decay and pretraining resolve to (its planned length), for the trial list."""
    from rllib_moeguide.rllib.fields import AUTO
    from rllib_moeguide.tune.sweep import validated_config

    config = validated_config(trial)
    parts = []
    if config.decay == AUTO and config.method_spec.pays_intrinsic and config.method_spec.decays:
        parts.append(f"decay auto={config.resolved_decay():.9g}")
    if config.pretrain_steps == AUTO and config.resolved_pretrain_steps():
        parts.append(f"pretrain auto={config.resolved_pretrain_steps()}")
    return "".join(f"  {part}" for part in parts)


if __name__ == "__main__":
    sys.exit(main())
