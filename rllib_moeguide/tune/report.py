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
import json
import logging
import os
import shutil
import sys
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from rllib_moeguide.tune.episodes import COLUMNS as EPISODE_COLUMNS
from rllib_moeguide.tune.episodes import read_episodes, records_from_results
from rllib_moeguide.tune.styles import row_style
from rllib_moeguide.tune.trial_files import (
    COLUMNS,
    DEFAULT_SMOOTHING,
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
        row["row"] = _row_name(meta["method"], meta["setting"])
        if records:
            n = final_episodes or meta["final_episodes"]
            last = records[-n:]
            for column, key in _FINAL_COLUMNS.values():
                if key is None:
                    continue
                values = [r[key] for r in last if r.get(key) is not None]
                row[column] = float(np.mean(values)) if values else None
            row["episodes"], row["window"] = len(last), f"last {n} episodes"
            row.update(_whole_run_checkpoints(records, _pretraining_iterations(curves, meta["trial"])))
            limit = _fall_limit(trial_dir, meta["env"])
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


def _pretraining_iterations(curves, trial: str) -> set | None:
    """The trial's training iterations at whose end it was still pretraining (episodes starting from demonstration
    states); None where its results do not log the phase (runs before the metric, other algorithms)."""
    if curves is None or not len(curves) or "pretraining" not in curves:
        return None
    logged = curves[(curves["trial"] == trial)].dropna(subset=["pretraining"])
    if logged.empty:
        return None
    return set(logged.loc[logged["pretraining"] > 0, "iteration"].astype(int))


def _fall_limit(trial_dir: str, env: str | None) -> int | None:
    """The time limit of a sparse locomotion trial's episodes (its env_config's max_episode_steps, else the
    env's); None for other envs."""
    from rllib_moeguide.envs import SPARSE_ENVS

    if env not in SPARSE_ENVS:
        return None
    with open(os.path.join(trial_dir, PARAMS_FILE)) as handle:
        env_config = json.load(handle)["trial"]["sections"].get("environment", {}).get("env_config") or {}
    if env_config.get("max_episode_steps"):
        return int(env_config["max_episode_steps"])
    import gymnasium as gym

    import rllib_moeguide.envs  # noqa: F401  (registers the sparse ids)

    # The sparse ids are registered without a limit of their own: the dense env they wrap keeps its TimeLimit.
    return gym.spec(env).max_episode_steps or gym.spec(SPARSE_ENVS[env][0]).max_episode_steps


def _whole_run_checkpoints(records: list[dict], pretraining_iterations: set | None = None) -> dict:
    """Over all of a trial's episode records: how many, how many reached a checkpoint, when the first of those ended,
    the furthest an episode's body ended up in x, and of the pretraining episodes (those that ended in an iteration
    at whose end the trial was still pretraining, so they started from a demonstration state) how many there were and
    how many reached a checkpoint -- whether pretraining itself ever crosses one (the paper: never).

    Checkpoint and x columns are None where no record logs them (not a sparse env; x: records written before
    2026-12-18); the pretraining ones where ``pretraining_iterations`` is None (the phase not logged).
    """
    logged = [r for r in records if r.get("checkpoints") is not None and not np.isnan(r["checkpoints"])]
    reached = [r for r in logged if r["checkpoints"] > 0]
    xs = [r["x_progress"] for r in records if r.get("x_progress") is not None and not np.isnan(r["x_progress"])]
    row = {
        "recorded_episodes": len(records),
        "episodes_with_checkpoints": len(reached) if logged else None,
        "first_checkpoint_env_steps": int(reached[0]["env_steps"]) if reached else None,
        "furthest_x_progress": float(max(xs)) if xs else None,
        "pretraining_episodes": None,
        "pretraining_episodes_with_checkpoints": None,
    }
    if pretraining_iterations is not None:
        during = [
            r
            for r in records
            if r.get("training_iteration") is not None and int(r["training_iteration"]) in pretraining_iterations
        ]
        row["pretraining_episodes"] = len(during)
        if logged:
            reached_ids = {id(r) for r in reached}
            row["pretraining_episodes_with_checkpoints"] = sum(id(r) in reached_ids for r in during)
    return row


#: The heading of ``checkpoints_reached.md`` (a report part only sparse envs have).
_REACHED_TITLE = "## Checkpoints reached over the whole run (sparse envs)"


def checkpoints_markdown(per_trial) -> str | None:
    """The whole-run checkpoint table of ``checkpoints_reached.md`` (None: no trial logs checkpoints)."""
    import pandas as pd

    known = per_trial.dropna(subset=["episodes_with_checkpoints"])
    if known.empty:
        return None
    lines = [
        "| method / setting | env | seeds that reached one | per seed: episodes with a checkpoint / recorded "
        "(first at env step; falls; furthest x at an episode's end; "
        "in pretraining: episodes with one / pretraining episodes) |",
        "|---|---|---:|---|",
    ]
    for (row, env), group in known.groupby(["row", "env"], sort=True):
        group = group.sort_values("seed")
        cells = []
        for _, trial in group.iterrows():
            first = (
                f", first at {int(trial['first_checkpoint_env_steps']):,}"
                if trial["episodes_with_checkpoints"] > 0
                else ""
            )
            falls = f"; {int(trial['falls'])} fell" if "falls" in trial and not pd.isna(trial["falls"]) else ""
            furthest = trial.get("furthest_x_progress")
            x = f"; furthest x {furthest:.1f}" if furthest is not None and not pd.isna(furthest) else ""
            during, hit = trial.get("pretraining_episodes"), trial.get("pretraining_episodes_with_checkpoints")
            pretraining = (
                f"; in pretraining {int(hit)} / {int(during)}"
                if not pd.isna(during) and during > 0 and not pd.isna(hit)
                else ""
            )
            cells.append(
                f"seed {trial['seed']}: {int(trial['episodes_with_checkpoints'])} / "
                f"{int(trial['recorded_episodes'])}{first}{falls}{x}{pretraining}"
            )
        hits = int((group["episodes_with_checkpoints"] > 0).sum())
        lines.append(f"| {row} | {env} | {hits} of {len(group)} | " + "; ".join(cells) + " |")
    return (
        f"{_REACHED_TITLE}\n\n"
        "Every recorded episode of each trial, not only the final window: an episode counts if it reached at "
        "least one checkpoint "
        '(in the point mazes: the goal); "first at" is the trial\'s lifetime env steps when the first such '
        "episode ended.\n\n" + "\n".join(lines) + "\n"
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


def _row_name(method: str, setting: str) -> str:
    return f"{method} ({setting})" if setting else method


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


def _plot(curves, episodes, path: str, curve_episodes: int) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    recorded = set(episodes["trial"]) if len(episodes) else set()
    series = []  # (env, method, setting, trial, env_steps, values)
    for trial, group in episodes.groupby("trial") if len(episodes) else []:
        group = group.dropna(subset=["return"])
        if len(group):
            first = group.iloc[0]
            rolling = group["return"].rolling(curve_episodes, min_periods=1).mean()
            series.append(
                (
                    first["env"],
                    first["method"],
                    first["setting"],
                    trial,
                    group["env_steps"].to_numpy(float),
                    rolling.to_numpy(float),
                )
            )
    if "extrinsic_return" in curves.columns:
        for trial, group in (
            curves[~curves["trial"].isin(recorded)].dropna(subset=["extrinsic_return"]).groupby("trial")
        ):
            group = group.sort_values("env_steps")
            first = group.iloc[0]
            series.append(
                (
                    first["env"],
                    first["method"],
                    first["setting"],
                    trial,
                    group["env_steps"].to_numpy(float),
                    group["extrinsic_return"].to_numpy(float),
                )
            )
    envs = sorted({s[0] for s in series if s[0] is not None})
    if not envs:
        return  # no episode finished yet
    # One style per row over the whole figure: a row that some env lacks does not shift the others' colours.
    styles = {row: row_style(i) for i, row in enumerate(sorted({(s[1], s[2]) for s in series}))}
    fig, axes = plt.subplots(1, len(envs), figsize=(5 * len(envs), 3.6), squeeze=False)
    for ax, env in zip(axes[0], envs):
        rows = {}
        for s in series:
            if s[0] == env:
                rows.setdefault((s[1], s[2]), []).append(s)
        for (method, setting), trials in sorted(rows.items()):
            horizon = min(t[4].max() for t in trials)
            grid = np.linspace(min(t[4].min() for t in trials), horizon, 50)
            ys = np.array([np.interp(grid, t[4], t[5]) for t in trials])
            mean, std = ys.mean(axis=0), ys.std(axis=0)
            color, linestyle = styles[(method, setting)]
            ax.plot(
                grid, mean, color=color, linestyle=linestyle, label=f"{_row_name(method, setting)} (n={len(trials)})"
            )
            ax.fill_between(grid, mean - std, mean + std, color=color, alpha=0.2)
        ax.set_title(env)
        ax.set_xlabel("env steps")
        what = (
            f"rolling mean of its last {curve_episodes} episodes"
            if recorded
            else f"RLlib per-iteration mean (window {_smoothing_text(curves)})"
        )
        ax.set_ylabel(f"extrinsic return\n({what}; mean ± std over seeds)", fontsize=8)
        ax.grid(alpha=0.3)
    axes[0][0].legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def _smoothing_text(curves) -> str:
    windows = sorted({int(w) for w in curves["smoothing"].dropna()}) if "smoothing" in curves else []
    if not windows:
        return f"{DEFAULT_SMOOTHING} episodes"
    return " or ".join(map(str, windows)) + (" episode" if windows == [1] else " episodes")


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
    if not any(part.startswith(_REACHED_TITLE) for part in parts) and os.path.isfile(reached):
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
    _plot(curves, episodes, os.path.join(out_dir, "learning_curves.png"), curve_episodes)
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
