"""Running a validated sweep with Ray Tune: the driver's data work, Ray, the Tuner, the report.

:func:`run` is what ``python -m rllib_moeguide.tune`` (:mod:`rllib_moeguide.tune.cli`) does after the sweep file is
read, validated, listed and costed: it prepares every trial's similarity model and demonstrations once on the driver,
starts (or joins) Ray, checks that every node sees the output, builds the Tuner (new, or restored with ``resume``)
with the episode recorder, the disk guard and the state backup, fits it, and writes the sweep's tables and figures.
Ray and Tune are imported inside: the CLI validates before either loads.
"""

from __future__ import annotations

import json
import logging
import os
import sys
import time

from rllib_moeguide.rllib.quiet import QUIET_ENV, quiet_requested
from rllib_moeguide.tune.plan import PLAN_FILE, start_refusal, sweep_plan
from rllib_moeguide.tune.storage import is_uri, join, write_text
from rllib_moeguide.tune.summary import closing_summary
from rllib_moeguide.tune.sweep import trial_label

__all__ = ["run", "STEPS", "RETURN"]

#: inductor's cache directory variable (= rllib_moeguide.rllib.fast.compiled.COMPILE_CACHE_ENV; not imported here:
#: that module loads RLlib, which the CLI leaves for after validation).
COMPILE_CACHE_ENV = "TORCHINDUCTOR_CACHE_DIR"
#: The metric a trial stops on (its env steps) and the console's return column.
STEPS = "env_runners/num_env_steps_sampled_lifetime"
RETURN = "env_runners/episode_return_mean"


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
