"""A sweep's trial directories and the files Tune writes in each: ``params.json`` (the trial's config: which trial of
the sweep it is) and ``result.json`` (one JSON line per training iteration: the curve columns, the timing, how far the
trial got). Read by the report (:mod:`rllib_moeguide.tune.report`), ``tune.keep`` and the benches.
"""

from __future__ import annotations

import json
import os
from collections.abc import Iterable, Iterator

__all__ = [
    "COLUMNS",
    "DEFAULT_FINAL_EPISODES",
    "DEFAULT_SMOOTHING",
    "FINAL_EPISODES",
    "PARAMS_FILE",
    "RESULT_FILE",
    "TIMING_KEYS",
    "env_steps_reached",
    "read_results",
    "result_lines",
    "result_value",
    "training_seconds",
    "trial_dirs",
    "trial_meta",
]

#: Tune's files in every trial directory (its names): the trial's config, and one JSON line per training iteration.
PARAMS_FILE = "params.json"
RESULT_FILE = "result.json"
#: Tune's timing of each result: seconds in this iteration, seconds in all of them so far, and when it was reported
#: (Unix time). Not curves; kept with them (tune.keep) so that a kept trial's run time can be checked.
TIMING_KEYS = ("time_this_iter_s", "time_total_s", "timestamp")

#: RLlib's ``metrics_num_episodes_for_smoothing`` when a trial's config does not set it.
DEFAULT_SMOOTHING = 100
#: Tune param-space key (and sweep-file key) of the final window in episodes; the paper's is 100.
FINAL_EPISODES = "final_episodes"
DEFAULT_FINAL_EPISODES = 100

#: result.json key (a ``/`` path) -> curve column.
COLUMNS = {
    "env_runners/num_env_steps_sampled_lifetime": "env_steps",
    "env_runners/episode_return_mean": "extrinsic_return",
    "moe_guide/episode_intrinsic_return_mean": "intrinsic_return",
    "env_runners/episode_len_mean": "episode_length",
    "env_runners/checkpoints_reached_mean": "checkpoints_reached",
    "env_runners/x_progress_mean": "x_progress",
    "moe_guide/beta": "beta",
    # 1.0 while episodes still start from demonstration states (at the iteration's end)
    "moe_guide/pretraining": "pretraining",
    "training_iteration": "iteration",
}
#: The result key of a trial's lifetime env steps (the ``env_steps`` column).
_ENV_STEPS_KEY = next(key for key, column in COLUMNS.items() if column == "env_steps")


def trial_dirs(experiment_dir: str) -> list[str]:
    """The directories under ``experiment_dir`` with a ``params.json`` (sorted); see :func:`trial_meta` for
    which are sweep trials."""
    if not os.path.isdir(experiment_dir):
        raise FileNotFoundError(f"sweep directory {experiment_dir!r} does not exist")
    return sorted(
        os.path.join(experiment_dir, d)
        for d in os.listdir(experiment_dir)
        if os.path.isfile(os.path.join(experiment_dir, d, PARAMS_FILE))
    )


def trial_meta(trial_dir: str) -> dict | None:
    """trial, env, method, setting, seed, smoothing, final_episodes of a sweep trial's directory (None: not a
    sweep trial)."""
    with open(os.path.join(trial_dir, PARAMS_FILE)) as handle:
        params = json.load(handle)
    trial = params.get("trial")
    if not isinstance(trial, dict):
        return None
    sections = trial["sections"]
    return {
        "trial": os.path.basename(trial_dir),
        "env": sections.get("environment", {}).get("env"),
        "method": trial["label"],
        "setting": ", ".join(
            f"{k.split('.')[-1]}={v}"
            for k, v in trial.get("setting", {}).items()
            if k not in ("debugging.seed", "environment.env")
        ),
        "seed": sections.get("debugging", {}).get("seed"),
        "smoothing": int(sections.get("reporting", {}).get("metrics_num_episodes_for_smoothing", DEFAULT_SMOOTHING)),
        "final_episodes": int(params.get(FINAL_EPISODES, DEFAULT_FINAL_EPISODES)),
    }


def result_value(result: dict, key: str):
    """A Tune result's value at ``key``, a ``/`` path into its nested dicts
    (``env_runners/episode_return_mean``); None if absent."""
    value = result
    for part in key.split("/"):
        value = value.get(part) if isinstance(value, dict) else None
    return value


def result_lines(path: str) -> Iterator[dict]:
    """Every whole line of Tune's ``result.json`` as written, one at a time (none if the trial has none yet).

    A resumed trial's repeated iterations are all there (see :func:`read_results` for one per
    iteration); a line cut by a crash is skipped (a resumed run writes on after it).
    """
    if not os.path.isfile(path):
        return
    with open(path) as handle:
        for line in handle:
            if not line.strip():
                continue
            try:
                yield json.loads(line)
            except json.JSONDecodeError:
                continue


def read_results(path: str) -> list[dict]:
    """The curve columns of Tune's ``result.json`` (one JSON object per line).

    Not ``progress.csv``: Tune fixes its columns at the first result, and the first
    iterations of an RL run often have no finished episode, hence no return column.
    A trial resumed from a checkpoint (``--resume``) appends the iterations after that
    checkpoint again: for each iteration the last result written is kept (the run that
    continued), in iteration order.
    """
    rows = [{column: result_value(result, key) for key, column in COLUMNS.items()} for result in result_lines(path)]
    if any(row["iteration"] is None for row in rows):
        return rows
    latest = {row["iteration"]: row for row in rows}  # later lines win
    return [latest[i] for i in sorted(latest)]


def training_seconds(results: Iterable[dict]) -> float | None:
    """Seconds a trial spent in its training iterations: Tune's ``time_this_iter_s`` summed over the last line of each
    iteration (:func:`result_lines`; a resumed trial's repeated iterations count once, as the run that continued);
    None if its lines carry no timing (e.g. trials kept before ``tune.keep`` kept :data:`TIMING_KEYS`).

    Ray's start, the similarity fit and the model's load before the first iteration are not in it.
    """
    latest: dict = {}
    for i, result in enumerate(results):
        seconds = result.get("time_this_iter_s")
        if seconds is not None:
            latest[result.get("training_iteration", f"line {i}")] = float(seconds)
    return sum(latest.values()) if latest else None


def env_steps_reached(results: Iterable[dict]) -> float | None:
    """How far a trial got: the largest lifetime env steps among its Tune results (:func:`result_lines`); None
    before any.

    The one measure for ``tune.keep``'s check against ``--planned`` and the longer run's progress
    (the tables take it from :func:`collect_curves`, the same column). The largest, not the last:
    a resumed trial repeats earlier iterations after its furthest one.
    """
    steps = [s for s in (result_value(result, _ENV_STEPS_KEY) for result in results) if s is not None]
    return max(steps, default=None)
