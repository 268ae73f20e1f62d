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
import json
import logging
import os
import sys
import time
from collections.abc import Sequence

from rllib_moeguide.rllib.quiet import QUIET_ENV, quiet_libraries, quiet_requested
from rllib_moeguide.tune.disk import OVERRIDE_FLAG, check_space, used_bytes
from rllib_moeguide.tune.disk import estimate as disk_estimate
from rllib_moeguide.tune.plan import PLAN_FILE, start_refusal, sweep_plan
from rllib_moeguide.tune.storage import is_uri, join, write_text
from rllib_moeguide.tune.summary import closing_summary
from rllib_moeguide.tune.sweep import SweepError, load_sweep, rescale_schedules, set_cpus_per_trial, trial_label

__all__ = ["main", "run"]

#: inductor's cache directory variable (= rllib_moeguide.rllib.fast.compiled.COMPILE_CACHE_ENV; not imported here:
#: that module loads RLlib, which the CLI leaves for after validation).
COMPILE_CACHE_ENV = "TORCHINDUCTOR_CACHE_DIR"

STEPS = "env_runners/num_env_steps_sampled_lifetime"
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
RETURN = "env_runners/episode_return_mean"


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


def _trial_name(trial) -> str:
    spec = (trial.config or {}).get("trial")
    if not isinstance(spec, dict):  # not a trial of this CLI's grid (a Tune state restored without its config)
        return str(trial.trial_id)
    spec = trial.config["trial"]
    sections = spec["sections"]
    env = str(sections.get("environment", {}).get("env", "env")).replace("/", "_")
    label = trial_label(spec).replace(" ", "_").replace("/", "_")
    return f"{trial.trial_id}_{env}_{label}_seed{sections.get('debugging', {}).get('seed')}"[:120]


def _nodes_missing(directory: str) -> list[str]:
    """The alive Ray nodes (as ``ip (node id)``) that don't see a marker file the driver writes into ``directory``."""
    import uuid

    import ray
    from ray.util.scheduling_strategies import NodeAffinitySchedulingStrategy

    os.makedirs(directory, exist_ok=True)
    marker = os.path.join(os.path.abspath(directory), f".visible-{uuid.uuid4().hex}")
    with open(marker, "w") as handle:
        handle.write("rllib_moeguide: is this directory shared by every node?\n")

    @ray.remote(num_cpus=0)
    def sees(path: str) -> bool:
        return os.path.isfile(path)

    try:
        nodes = [n for n in ray.nodes() if n.get("Alive")]
        seen = ray.get(
            [
                sees.options(scheduling_strategy=NodeAffinitySchedulingStrategy(n["NodeID"], soft=False)).remote(marker)
                for n in nodes
            ]
        )
    finally:
        os.remove(marker)
    return [f"{n['NodeManagerAddress']} ({n['NodeID'][:8]})" for n, ok in zip(nodes, seen) if not ok]


def run(
    spec,
    *,
    output: str,
    stop: int,
    address: str | None,
    resume: bool,
    max_concurrent: int | None,
    checkpoint_bytes: int = 0,
) -> int:
    """Run (or, with ``resume``, continue) a validated sweep: the driver's data work, Ray, Tune, the report.

    ``checkpoint_bytes``: one trial's largest checkpoint (:func:`rllib_moeguide.tune.disk.estimate`); with a local
    output, the sweep stops at its last checkpoints when less than the running trials' next ones is free
    (:class:`~rllib_moeguide.tune.guard.DiskGuard`).
    """
    # Tune's newer console output ignores custom reporters; ours shows env, method, steps, return, beta.
    os.environ.setdefault("RAY_AIR_NEW_OUTPUT", "0")
    import ray
    from ray import tune

    from rllib_moeguide.tune.prepare import model_cache_dir, prepare_trials, publish

    experiment = join(output, spec.name)
    plan = sweep_plan(spec, stop)
    refused = start_refusal(tune, experiment, plan, resume)
    if refused:
        print(f"error: {refused}", file=sys.stderr)
        return 2
    # Fitted models are cached on the driver only (trials get theirs by value): beside a local --output, else locally.
    cache = model_cache_dir(output)
    os.makedirs(cache, exist_ok=True)
    trials = [dict(trial, name=trial_label(trial)) for trial in spec.trials]  # name: shown in the progress table
    # The data work, once, on the driver: trials get their models and demonstrations by value (no shared disk needed).
    payloads = prepare_trials(trials, cache)
    nodes = _start_ray(ray, address, _trial_env_vars(output))
    if nodes > 1 and not is_uri(output):  # a URI is the cluster's to reach (credentials are the user's)
        unseen = _nodes_missing(experiment)
        if unseen:
            ray.shutdown()
            print(_unseen_output_error(output, unseen, nodes), file=sys.stderr)
            return 2
    publish(payloads)
    tuner = _tuner(
        tune,
        spec,
        trials,
        cache=cache,
        output=output,
        stop=stop,
        max_concurrent=max_concurrent,
        experiment=experiment,
        resume=resume,
        checkpoint_bytes=checkpoint_bytes,
    )
    if not resume:
        write_text(join(experiment, PLAN_FILE), json.dumps(plan, indent=1))
    started = time.monotonic()
    results = tuner.fit()
    ray.shutdown()  # flushes the trials' last log lines now, not after our summary
    from rllib_moeguide.tune.guard import tripped

    if (stopped := tripped()) is not None:
        print(f"error: {stopped}", file=sys.stderr, flush=True)
    return _report_run(
        spec, results, experiment=experiment, stop=stop, planned=len(trials), seconds=time.monotonic() - started
    )


def _trial_env_vars(output: str) -> dict:
    """The environment of the trial processes: this package on their path, the shared compile cache, quiet output."""
    # Trials run in fresh worker processes: they must import this package from the same place.
    package_root = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
    env_vars = {"PYTHONPATH": os.pathsep.join(filter(None, [package_root, os.environ.get("PYTHONPATH")]))}
    if not is_uri(output) and COMPILE_CACHE_ENV not in os.environ:
        # fast_path(compile=True): trials (and restarts) share compiled kernels through one on-disk cache.
        env_vars[COMPILE_CACHE_ENV] = os.path.abspath(os.path.join(output, "torch_compile_cache"))
    if quiet_requested():  # the trial processes quiet themselves (rllib_moeguide.tune.trial)
        env_vars.update(
            {QUIET_ENV: "1", "PYTHONWARNINGS": os.environ.get("PYTHONWARNINGS", "ignore::DeprecationWarning")}
        )
    return env_vars


def _start_ray(ray, address: str | None, env_vars: dict) -> int:
    """Start a local Ray instance or join ``address``; says which, and returns the number of live nodes."""
    init = dict(
        runtime_env={"env_vars": env_vars},
        include_dashboard=False,
        logging_level=logging.WARNING if quiet_requested() else logging.INFO,
    )
    if address:
        ray.init(address=address, **init)
    else:
        ray.init(num_cpus=os.cpu_count(), **init)
    nodes = sum(1 for node in ray.nodes() if node.get("Alive"))
    where = f"joined the Ray cluster at {address}" if address else "started a local Ray instance"
    print(f"{where}: {nodes} node(s), {ray.cluster_resources().get('CPU', 0):g} CPUs", flush=True)
    return nodes


def _unseen_output_error(output: str, unseen: list, nodes: int) -> str:
    return (
        f"error: --output {output!r} is not visible on {len(unseen)} of {nodes} Ray node(s) ({', '.join(unseen)}): "
        "Tune writes checkpoints and results there from every node. On a cluster whose nodes share no filesystem, "
        "give --output a directory on a mount every node shares (NFS, a cloud filestore, ...) at the same path; "
        "trials need nothing else from the driver's disk (their models and demonstrations come from the driver)"
    )


def _reporter(tune):
    """The console table: env, method / setting, seed, env steps, extrinsic return, beta, iteration."""
    return tune.CLIReporter(
        metric_columns={
            STEPS: "env steps",
            RETURN: "extrinsic return",
            "moe_guide/beta": "beta",
            "training_iteration": "iter",
        },
        parameter_columns={
            "trial/sections/environment/env": "env",
            "trial/name": "method / setting",
            "trial/sections/debugging/seed": "seed",
        },
        max_report_frequency=30,
        max_column_length=36,  # env ids such as rllib_moeguide/PointMaze_Medium-v0 whole, not "rllib_moeguide/_37b0"
        sort_by_metric=False,
    )


def _tuner(
    tune,
    spec,
    trials: list,
    *,
    cache: str,
    output: str,
    stop: int,
    max_concurrent: int | None,
    experiment: str,
    resume: bool,
    checkpoint_bytes: int = 0,
):
    """The Tuner of the sweep: restored from ``experiment`` with ``resume``, else a new grid over ``trials``."""
    from rllib_moeguide.tune.guard import DiskGuard
    from rllib_moeguide.tune.recorder import EpisodeRecorder
    from rllib_moeguide.tune.trial import MODEL_CACHE, trainable_for
    from rllib_moeguide.tune.trial_files import FINAL_EPISODES

    callbacks = [EpisodeRecorder()]  # every trial's episodes.csv
    if not is_uri(output):
        from rllib_moeguide.tune.backup import StateBackup

        callbacks += [DiskGuard(experiment, checkpoint_bytes), StateBackup(experiment)]
    if resume:
        return tune.Tuner.restore(experiment, trainable=trainable_for(spec.algorithm), resume_errored=True)
    return tune.Tuner(
        trainable_for(spec.algorithm),
        param_space={"trial": tune.grid_search(trials), MODEL_CACHE: cache, FINAL_EPISODES: spec.final_episodes},
        tune_config=tune.TuneConfig(
            max_concurrent_trials=max_concurrent,
            reuse_actors=False,
            trial_name_creator=_trial_name,
            trial_dirname_creator=_trial_name,
        ),
        run_config=tune.RunConfig(
            name=spec.name,
            storage_path=output,
            stop={STEPS: stop},
            checkpoint_config=tune.CheckpointConfig(
                checkpoint_frequency=spec.checkpoint_every, checkpoint_at_end=True, num_to_keep=2
            ),
            failure_config=tune.FailureConfig(max_failures=spec.max_failures),
            progress_reporter=_reporter(tune),
            callbacks=callbacks,
            verbose=1,
        ),
    )


def _report_run(spec, results, *, experiment: str, stop: int, planned: int, seconds: float) -> int:
    """Write the sweep's report, print its tables and closing lines; 0 if every planned trial finished, else 1."""
    from rllib_moeguide.tune.report import write_report_at

    errors = [r for r in results if r.error is not None]
    finished = sum(
        1
        for r in results
        if r.error is None and (r.metrics or {}).get("env_runners", {}).get("num_env_steps_sampled_lifetime", 0) >= stop
    )
    # Against the planned trials, not Tune's results: with max_concurrent, Tune creates trials as slots free up, so
    # an interrupt before the last ones started leaves them out of `results` altogether.
    status = (
        None
        if finished >= planned
        else (f"partial: {finished} of {planned} trials finished ({stop} env steps each); continue with `--resume`")
    )
    try:
        report, written_to = write_report_at(experiment, status=status)
    except OSError as err:
        from rllib_moeguide.tune.guard import disk_full_line, is_disk_full

        if not is_disk_full(err):
            raise
        print(f"error: {disk_full_line(experiment, 'the report could not be written')}", file=sys.stderr)
        return 1
    print(report.summary_markdown)
    print(f"\ntables and figures: {written_to}\n")
    print(
        closing_summary(
            spec.name,
            report.per_trial,
            experiment=experiment,
            report_dir=written_to,
            seconds=seconds,
            stop_env_steps=stop,
            reading=spec.reading,
            status=status,
            file_stop_env_steps=spec.stop_env_steps,
        ),
        flush=True,
    )
    if errors:
        print(f"{len(errors)} trial(s) failed; see {experiment}", file=sys.stderr)
    if status:
        print(status, file=sys.stderr)
        return 1
    return 0


if __name__ == "__main__":
    sys.exit(main())
