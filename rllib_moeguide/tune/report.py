"""Paper-style tables and figures from a (finished or partial) sweep: ``python -m rllib_moeguide.tune.report DIR``.

``DIR`` is a Tune experiment directory written by ``python -m rllib_moeguide.tune``
(``OUTPUT/NAME``). Each trial's **final figures** are the means over its last N finished
episodes (``final_episodes`` of the sweep file, 100 unless it says otherwise, the paper's
window; ``--final-episodes`` overrides), read from its ``episodes.csv`` (see
:mod:`rllib_moeguide.tune.episodes`). Trials of runs without episode records (older
versions) fall back to RLlib's ``episode_return_mean`` of their last iteration -- the mean
over the episodes that finished *in that iteration* only -- and the tables say so.
Written to ``DIR/report/``:

* ``final_per_trial.csv`` -- one row per trial: ``trial, row, env, seed, final_extrinsic,
  final_intrinsic, final_length, final_checkpoints, final_falls, final_x_progress, episodes``
  (episodes averaged), ``window``, and over the whole run ``recorded_episodes``,
  ``episodes_with_checkpoints`` (episodes that reached at least one checkpoint / the goal),
  ``first_checkpoint_env_steps`` (lifetime env steps at the end of the first such episode;
  empty if none, or not a sparse env), ``falls``, ``pretraining_episodes`` and
  ``pretraining_episodes_with_checkpoints`` (the episodes that ended while the trial was still
  pretraining -- they started from demonstration states -- and how many of them reached a
  checkpoint; from the ``moe_guide/pretraining`` metric of result.json) and
  ``furthest_x_progress`` (the furthest an episode's body ended up in x; sparse locomotion envs);
* ``checkpoints_reached.md`` (sparse envs) -- per method/setting and env: how many seeds ever
  reached a checkpoint, and per seed the episodes that did, when the first one ended, the
  falls, the furthest x and the pretraining episodes that reached one;
* ``final_extrinsic.csv`` / ``.md`` -- the paper's tables: mean +- std over seeds of the
  trials' final extrinsic return; rows = method/setting, columns = envs;
* ``final_intrinsic``, ``final_length``, ``final_checkpoints`` (``.csv`` / ``.md``) -- the
  same for the intrinsic return (sum of R_sim per episode), the episode length (in the
  sparse envs an early fall ends the episode with a total of -1, so the return alone does
  not tell surviving with no checkpoint from falling), the checkpoints reached, the share of
  falls and the x progress (sparse envs; see :mod:`rllib_moeguide.rllib.callbacks`), where logged;
* ``episodes.csv`` -- every recorded episode of every trial, with the rolling mean drawn;
* ``curves.csv`` -- every trial's per-iteration metrics from ``result.json`` (RLlib's windows);
* ``learning_curves.png`` -- mean +- std over seeds of each trial's rolling mean over its
  last ``--curve-episodes`` episodes against env steps (per-iteration values for trials
  without records), one panel per env;
* ``trajectories.png`` -- point-maze sweeps only: each trial's final policy's path on the maze
  (:mod:`rllib_moeguide.tune.trajectories`).

Which directories are trials and what Tune wrote in them is :mod:`rllib_moeguide.tune.trial_files` (re-exported
here).
"""

from __future__ import annotations

import argparse
import errno
import logging
import os
import shutil
import sys
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from rllib_moeguide.tune.episodes import COLUMNS as EPISODE_COLUMNS
from rllib_moeguide.tune.episodes import read_episodes, records_from_results
from rllib_moeguide.tune.figure import plot_learning_curves
from rllib_moeguide.tune.reached import (
    REACHED_TITLE,
    checkpoints_markdown,
    fall_limit,
    pretraining_iterations,
    whole_run_checkpoints,
)
from rllib_moeguide.tune.styles import row_name
from rllib_moeguide.tune.trial_files import (
    COLUMNS,
    PARAMS_FILE,
    RESULT_FILE,
    TIMING_KEYS,
    env_steps_reached,
    read_results,
    result_lines,
    result_value,
    training_seconds,
    trial_dirs,
    trial_meta,
)

logger = logging.getLogger(__name__)

__all__ = [
    "collect_curves",
    "collect_episodes",
    "final_per_trial",
    "final_table",
    "write_report",
    "Report",
    "main",
    "FINAL_TABLES",
    "env_steps_reached",
    "read_results",
    "result_lines",
    "result_value",
    "training_seconds",
    "trial_dirs",
    "trial_meta",
    "PARAMS_FILE",
    "RESULT_FILE",
    "TIMING_KEYS",
]

#: Episodes of the rolling mean drawn in learning_curves.png.
DEFAULT_CURVE_EPISODES = 10
#: Final-table value -> (per-trial column, episode-record column).
_FINAL_COLUMNS = {
    "extrinsic_return": ("final_extrinsic", "return"),
    "intrinsic_return": ("final_intrinsic", "intrinsic_return"),
    "episode_length": ("final_length", "length"),
    "checkpoints_reached": ("final_checkpoints", "checkpoints"),
    "falls": ("final_falls", None),  # computed per trial (final_per_trial): episodes that ended before the time limit
    "x_progress": ("final_x_progress", "x_progress"),
}

#: (curve column, file name, title) of the final tables.
FINAL_TABLES = (
    ("extrinsic_return", "final_extrinsic", "Final mean extrinsic return"),
    ("intrinsic_return", "final_intrinsic", "Final mean intrinsic return (sum of R_sim per episode)"),
    ("episode_length", "final_length", "Final mean episode length"),
    (
        "checkpoints_reached",
        "final_checkpoints",
        "Final mean checkpoints reached per episode (sparse envs, falls included)",
    ),
    ("falls", "final_falls", "Final share of episodes that fell (sparse locomotion envs: ended before the time limit)"),
    (
        "x_progress",
        "final_x_progress",
        "Final mean x progress per episode (sparse locomotion envs: x at the end minus x at the start)",
    ),
)


@dataclass
class Report:
    out_dir: str
    summary_markdown: str
    num_trials: int
    per_trial: object = None  #: final_per_trial's DataFrame


def _trial_records(trial_dir: str) -> list[dict] | None:
    """The trial's episode records: its episodes.csv, else those carried in result.json; None for runs without
    records."""
    records = read_episodes(trial_dir)
    if records is not None:
        return records
    path = os.path.join(trial_dir, RESULT_FILE)
    if not os.path.isfile(path):
        return None
    with open(path) as handle:
        return records_from_results(handle)


def all_records(experiment_dir: str) -> dict[str, list[dict] | None]:
    """Every sweep trial's episode records (see :func:`_trial_records`), read once, by trial directory."""
    return {trial_dir: _trial_records(trial_dir) for trial_dir in trial_dirs(experiment_dir) if trial_meta(trial_dir)}


def collect_episodes(experiment_dir: str, records: dict | None = None):
    """One row per recorded episode of every sweep trial (trial metadata + the record's columns), in each trial's order.

    ``records``: :func:`all_records` of the sweep, if already read.
    """
    import pandas as pd

    records_of = all_records(experiment_dir) if records is None else records
    meta_keys = ("trial", "env", "method", "setting", "seed")
    frames = []
    for trial_dir in trial_dirs(experiment_dir):
        meta = trial_meta(trial_dir)
        records = records_of.get(trial_dir) if meta else None
        if records:
            frame = pd.DataFrame(records)
            for i, key in enumerate(meta_keys):
                frame.insert(i, key, meta[key])
            frame.insert(len(meta_keys), "episode", np.arange(1, len(frame) + 1))
            frames.append(frame)
    columns = [*meta_keys, "episode", *EPISODE_COLUMNS]
    return pd.concat(frames, ignore_index=True) if frames else pd.DataFrame(columns=columns)


def final_per_trial(experiment_dir: str, final_episodes: int | None = None, curves=None, records: dict | None = None):
    """One row per trial: its final figures and the episodes they average (see the module docstring).

    Args:
        final_episodes: The window in episodes; None: each trial's own (its sweep file's ``final_episodes``).
        curves: :func:`collect_curves` of the sweep, if already read (the fallback for trials without records).
        records: :func:`all_records` of the sweep, if already read.
    """
    import pandas as pd

    curves = collect_curves(experiment_dir) if curves is None else curves
    records_of = all_records(experiment_dir) if records is None else records
    rows = []
    for trial_dir in trial_dirs(experiment_dir):
        meta = trial_meta(trial_dir)
        if meta is None:
            continue
        records = records_of.get(trial_dir)
        row = {k: meta[k] for k in ("trial", "env", "seed")}
        row["row"] = row_name(meta["method"], meta["setting"])
        if records:
            n = final_episodes or meta["final_episodes"]
            last = records[-n:]
            for column, key in _FINAL_COLUMNS.values():
                if key is None:
                    continue
                values = [r[key] for r in last if r.get(key) is not None]
                row[column] = float(np.mean(values)) if values else None
            row["episodes"], row["window"] = len(last), f"last {n} episodes"
            row.update(whole_run_checkpoints(records, pretraining_iterations(curves, meta["trial"])))
            limit = fall_limit(trial_dir, meta["env"])
            if limit is not None:  # sparse locomotion: an episode that ended before the time limit fell
                row["falls"] = sum(1 for r in records if r["length"] < limit)
                row["final_falls"] = float(np.mean([r["length"] < limit for r in last]))
        elif records is None:  # a run without episode records: RLlib's value at the last iteration
            trial_curve = curves[curves["trial"] == meta["trial"]] if len(curves) else curves
            if trial_curve is None or trial_curve.empty:
                continue
            for value, (column, _) in _FINAL_COLUMNS.items():
                known = trial_curve.dropna(subset=[value]) if value in trial_curve else trial_curve.iloc[0:0]
                row[column] = float(known.sort_values("iteration")[value].iloc[-1]) if len(known) else None
            row["episodes"], row["window"] = None, f"RLlib per-iteration window (at most {meta['smoothing']})"
        else:
            continue  # recorded, but no episode finished yet
        rows.append(row)
    columns = [
        "trial",
        "row",
        "env",
        "seed",
        "final_extrinsic",
        "final_intrinsic",
        "final_length",
        "final_checkpoints",
        "final_falls",
        "final_x_progress",
        "episodes",
        "window",
        *WHOLE_RUN_COLUMNS,
        "furthest_x_progress",
    ]
    frame = pd.DataFrame(rows, columns=columns)
    return frame.astype(
        {column: "Int64" for column in WHOLE_RUN_COLUMNS}
    )  # counts stay integers where some are missing


#: final_per_trial's whole-run columns (trials with episode records; falls: sparse locomotion envs only;
#: pretraining_*: trials whose results log the pretraining phase).
WHOLE_RUN_COLUMNS = (
    "recorded_episodes",
    "episodes_with_checkpoints",
    "first_checkpoint_env_steps",
    "falls",
    "pretraining_episodes",
    "pretraining_episodes_with_checkpoints",
)


def collect_curves(experiment_dir: str):
    """One row per (trial, iteration): trial, env, method, setting, seed, smoothing + the curve columns.

    ``smoothing`` is the trial's ``metrics_num_episodes_for_smoothing`` (the episodes each
    logged mean is taken over).
    """
    import pandas as pd

    frames = []
    for trial_dir in trial_dirs(experiment_dir):
        meta = trial_meta(trial_dir)
        if meta is None:
            continue  # not a sweep trial
        rows = read_results(os.path.join(trial_dir, RESULT_FILE))
        if not rows:
            continue  # started but no result yet (partial sweep)
        frame = pd.DataFrame(rows)
        for i, key in enumerate(("trial", "env", "method", "setting", "seed", "smoothing")):
            frame.insert(i, key, meta[key])
        frames.append(frame)
    if not frames:
        return pd.DataFrame(columns=["trial", "env", "method", "setting", "seed", "smoothing", *COLUMNS.values()])
    return pd.concat(frames, ignore_index=True)


def final_table(per_trial, value: str = "extrinsic_return"):
    """(numeric table, display table): mean and std over seeds of :func:`final_per_trial`'s final ``value``."""
    column = _FINAL_COLUMNS[value][0]
    known = per_trial.dropna(subset=[column]) if column in per_trial else per_trial.iloc[0:0]
    if known.empty:
        return None, None
    stats = known.groupby(["row", "env"])[column].agg(["mean", "std", "count"]).reset_index()
    stats["std"] = stats["std"].fillna(0.0)
    display = stats.assign(
        cell=[f"{m:.2f} ± {s:.2f} (n={int(n)})" for m, s, n in zip(stats["mean"], stats["std"], stats["count"])]
    )
    display = display.pivot(index="row", columns="env", values="cell").fillna("—")
    display.index.name = "method / setting"
    return stats, display


def _window_text(per_trial) -> str:
    """What each trial's value averages, in words, for the tables' headers."""
    recorded = per_trial[per_trial["episodes"].notna()]
    parts = []
    if len(recorded):
        windows = sorted(set(recorded["window"]))
        counts = recorded["episodes"].astype(int)
        here = (
            f"{counts.min()}–{counts.max()} here, see `episodes` in final_per_trial.csv"
            if counts.min() != counts.max()
            else f"{counts.min()} each here"
        )
        parts.append(f"the mean over its {' or '.join(windows)} (fewer if it finished fewer: {here})")
    unrecorded = per_trial[per_trial["episodes"].isna()]
    if len(unrecorded):
        windows = " or ".join(sorted(set(unrecorded["window"])))
        parts.append(
            f"for {len(unrecorded)} trial(s) without episode records, RLlib's `episode_return_mean` (and kin) "
            "at its last "
            f"iteration: the mean over the episodes that finished in that iteration only ({windows})"
        )
    return "; ".join(parts)


def _markdown(display) -> str:
    header = "| " + " | ".join([display.index.name, *map(str, display.columns)]) + " |"
    rule = "|" + "---|" * (len(display.columns) + 1)
    rows = ["| " + " | ".join([str(index), *map(str, row)]) + " |" for index, row in zip(display.index, display.values)]
    return "\n".join([header, rule, *rows])


def write_report(
    experiment_dir: str,
    out_dir: str | None = None,
    *,
    final_episodes: int | None = None,
    curve_episodes: int = DEFAULT_CURVE_EPISODES,
    status: str | None = None,
) -> Report:
    """Write tables, curves and figure for ``experiment_dir``; works on partial sweeps and on trials with no
    finished episode.

    Args:
        final_episodes: Override every trial's final window (episodes); None: the sweep file's.
        curve_episodes: Episodes of the rolling mean in the figure.
        status: A line every table states first (e.g. that the sweep is partial).
    """
    curves = collect_curves(experiment_dir)
    records = all_records(experiment_dir)  # each trial's episodes.csv read once
    episodes = collect_episodes(experiment_dir, records)
    per_trial = final_per_trial(experiment_dir, final_episodes, curves=curves, records=records)
    final_dir = out_dir or os.path.join(experiment_dir, "report")
    os.makedirs(final_dir, exist_ok=True)
    # Every file is written into a staging directory inside the report's and then renamed over its old version: a
    # full disk or a crash mid-report leaves every previous file whole (nothing is renamed before all are written),
    # and whatever else the directory holds (a sweep's trials, when the report is written beside them) is untouched.
    staging = os.path.join(final_dir, f".writing-{os.getpid()}")
    shutil.rmtree(staging, ignore_errors=True)
    os.makedirs(staging)
    try:
        parts = _write_report_files(
            experiment_dir, staging, curves, episodes, per_trial, curve_episodes=curve_episodes, status=status
        )
        for name in os.listdir(staging):
            os.replace(os.path.join(staging, name), os.path.join(final_dir, name))
    finally:
        shutil.rmtree(staging, ignore_errors=True)
    reached = os.path.join(final_dir, "checkpoints_reached.md")
    if not any(part.startswith(REACHED_TITLE) for part in parts) and os.path.isfile(reached):
        os.remove(reached)  # a report of an earlier state of the same directory
    return Report(final_dir, "\n\n".join(parts), len(per_trial), per_trial)


def _write_report_files(
    experiment_dir: str, out_dir: str, curves, episodes, per_trial, *, curve_episodes: int, status: str | None
) -> list[str]:
    """Every file of the report into ``out_dir``; returns the markdown parts of its summary."""
    curves.to_csv(os.path.join(out_dir, "curves.csv"), index=False)
    if len(episodes):
        rolling = episodes.groupby("trial")["return"].transform(
            lambda r: r.rolling(curve_episodes, min_periods=1).mean()
        )
        episodes.assign(**{f"return_rolling_{curve_episodes}": rolling}).to_csv(
            os.path.join(out_dir, "episodes.csv"), index=False
        )
    per_trial.to_csv(os.path.join(out_dir, "final_per_trial.csv"), index=False)
    parts = [
        f"# {os.path.basename(os.path.normpath(experiment_dir))}: {len(per_trial)} trial(s) with results"
        + (f" -- {status}" if status else "")
    ]
    window = _window_text(per_trial) if len(per_trial) else ""
    for value, name, title in FINAL_TABLES:
        stats, display = final_table(per_trial, value)
        if stats is None:
            continue
        stats.to_csv(os.path.join(out_dir, f"{name}.csv"), index=False)
        warning = f"**{status}**\n\n" if status else ""
        markdown = (
            f"## {title}\n\n{warning}mean ± std over seeds (n = seeds); each trial's value is {window}.\n\n"
            f"{_markdown(display)}\n"
        )
        with open(os.path.join(out_dir, f"{name}.md"), "w") as handle:
            handle.write(markdown)
        parts.append(markdown)
    reached = checkpoints_markdown(per_trial)
    reached_path = os.path.join(out_dir, "checkpoints_reached.md")
    if reached:
        with open(reached_path, "w") as handle:
            handle.write(reached)
        parts.append(reached)
    plot_learning_curves(curves, episodes, os.path.join(out_dir, "learning_curves.png"), curve_episodes)
    try:  # point mazes: the final policies' paths on the maze (report/trajectories.png)
        from rllib_moeguide.tune.trajectories import TRAJECTORIES, maze_trajectories

        maze_trajectories(experiment_dir, per_trial, os.path.join(out_dir, TRAJECTORIES))
    except Exception as err:  # noqa: BLE001 - a figure must not cost the tables
        if isinstance(err, OSError) and err.errno in (errno.ENOSPC, errno.EDQUOT):
            raise  # a full disk is the report's failure, not a figure's
        logger.warning("report: could not draw %s (%s: %s)", "trajectories.png", type(err).__name__, err)
    return parts


def write_report_at(experiment: str, out: str | None = None, **options) -> tuple[Report, str]:
    """:func:`write_report` for a sweep at a local path or a filesystem URI (s3://, gs://, file://, ...).

    A URI sweep is read from a local copy without its checkpoints; the report goes to ``out``
    (a local path or a URI), by default beside the sweep (``<experiment>/report``).

    Returns:
        The report and where it was written.
    """
    from rllib_moeguide.tune.storage import is_uri, join, local_copy, upload_dir

    with local_copy(experiment) as local:  # the experiment itself when it is local
        report = write_report(local, out if out is not None and not is_uri(out) else None, **options)
        target = (
            out
            if out is not None and is_uri(out)
            else (join(experiment, "report") if out is None and is_uri(experiment) else None)
        )
        if target is not None:
            upload_dir(report.out_dir, target)
    return report, target or report.out_dir


def main(argv: Sequence[str] | None = None) -> int:
    parser = argparse.ArgumentParser(
        prog="python -m rllib_moeguide.tune.report", description="Rebuild tables and figures of a sweep."
    )
    parser.add_argument(
        "dir", help="sweep directory (OUTPUT/NAME of python -m rllib_moeguide.tune; a local path or a filesystem URI)"
    )
    parser.add_argument("--out", default=None, help="where to write (default: DIR/report; a local path or a URI)")
    parser.add_argument(
        "--final-episodes",
        type=int,
        default=None,
        help="final figures over each trial's last N episodes (default: the sweep file's final_episodes, else 100)",
    )
    parser.add_argument(
        "--curve-episodes",
        type=int,
        default=DEFAULT_CURVE_EPISODES,
        help="episodes of the rolling mean in learning_curves.png",
    )
    args = parser.parse_args(argv)
    for flag, value in (("--final-episodes", args.final_episodes), ("--curve-episodes", args.curve_episodes)):
        if value is not None and value < 1:
            print(f"error: {flag} must be >= 1, got {value}", file=sys.stderr)
            return 2
    try:
        report, written_to = write_report_at(
            args.dir, args.out, final_episodes=args.final_episodes, curve_episodes=args.curve_episodes
        )
    except FileNotFoundError as err:
        print(f"error: {err}", file=sys.stderr)
        return 2
    except OSError as err:
        if err.errno not in (errno.ENOSPC, errno.EDQUOT):
            raise
        from rllib_moeguide.tune.disk import free_bytes, human

        where = args.out or args.dir
        print(
            f"error: the report could not be written: {where} has {human(free_bytes(where))} free ({err.strerror}); "
            "the previous report, if any, is unchanged -- free space and run the same command again",
            file=sys.stderr,
        )
        return 1
    print(report.summary_markdown)
    print(f"\nwritten to {written_to}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
