"""Paper-style tables and figures from a (finished or partial) sweep: ``python -m rllib_moeguide.tune.report DIR``.

``DIR`` is a Tune experiment directory written by ``python -m rllib_moeguide.tune``
(``OUTPUT/NAME``). Written to ``DIR/report/``:

Curves are read from each trial's ``result.json``.

* ``curves.csv`` -- every trial's learning curve (env steps, extrinsic return, intrinsic
  return per episode, beta), long format, one row per training iteration;
* ``final_extrinsic.csv`` / ``.md`` -- the paper's tables: final mean return of each
  trial = RLlib's ``episode_return_mean`` at its last iteration (the mean over the trial's
  last ``metrics_num_episodes_for_smoothing`` episodes, 100 unless the sweep file sets
  it; the tables say which), then mean +- std over seeds; rows = method/setting,
  columns = envs;
* ``final_intrinsic.csv`` / ``.md`` -- the same for the intrinsic return (sum of R_sim
  per episode), where logged;
* ``final_length.csv`` / ``.md`` -- the same for the mean episode length (how long agents
  survive: in the sparse envs an early fall ends the episode with a total of -1, so
  the return alone does not tell surviving with no checkpoint from falling);
* ``final_checkpoints.csv`` / ``.md`` -- the same for the checkpoints reached per
  episode in the sparse envs (falls included; see :mod:`rllib_moeguide.rllib.callbacks`);
* ``learning_curves.png`` -- mean curve with +-std shaded, one panel per env.
"""

from __future__ import annotations

import argparse
import json
import os
import sys
from dataclasses import dataclass
from typing import Optional, Sequence

import numpy as np

__all__ = ["collect_curves", "final_table", "write_report", "Report", "main", "FINAL_TABLES"]

#: RLlib's ``metrics_num_episodes_for_smoothing`` when a trial's config does not set it.
DEFAULT_SMOOTHING = 100

COLUMNS = {
    "env_runners/num_env_steps_sampled_lifetime": "env_steps",
    "env_runners/episode_return_mean": "extrinsic_return",
    "moe_guide/episode_intrinsic_return_mean": "intrinsic_return",
    "env_runners/episode_len_mean": "episode_length",
    "env_runners/checkpoints_reached_mean": "checkpoints_reached",
    "moe_guide/beta": "beta",
    "training_iteration": "iteration",
}

#: (curve column, file name, title) of the final tables.
FINAL_TABLES = (
    ("extrinsic_return", "final_extrinsic", "Final mean extrinsic return"),
    ("intrinsic_return", "final_intrinsic", "Final mean intrinsic return (sum of R_sim per episode)"),
    ("episode_length", "final_length", "Final mean episode length"),
    ("checkpoints_reached", "final_checkpoints", "Final mean checkpoints reached per episode (sparse envs, falls included)"),
)


@dataclass
class Report:
    out_dir: str
    summary_markdown: str
    num_trials: int


def _trial_dirs(experiment_dir: str) -> list[str]:
    if not os.path.isdir(experiment_dir):
        raise FileNotFoundError(f"sweep directory {experiment_dir!r} does not exist")
    return sorted(
        os.path.join(experiment_dir, d) for d in os.listdir(experiment_dir)
        if os.path.isfile(os.path.join(experiment_dir, d, "params.json"))
    )


def collect_curves(experiment_dir: str):
    """One row per (trial, iteration): trial, env, method, setting, seed, smoothing + the curve columns.

    ``smoothing`` is the trial's ``metrics_num_episodes_for_smoothing`` (the episodes each
    logged mean is taken over).
    """
    import pandas as pd

    frames = []
    for trial_dir in _trial_dirs(experiment_dir):
        with open(os.path.join(trial_dir, "params.json")) as handle:
            params = json.load(handle)
        trial = params.get("trial")
        if not isinstance(trial, dict):
            continue  # not a sweep trial
        rows = _read_results(os.path.join(trial_dir, "result.json"))
        if not rows:
            continue  # started but no result yet (partial sweep)
        frame = pd.DataFrame(rows)
        sections = trial["sections"]
        setting = ", ".join(f"{k.split('.')[-1]}={v}" for k, v in trial.get("setting", {}).items() if k not in ("debugging.seed", "environment.env"))
        frame.insert(0, "smoothing", int(sections.get("reporting", {}).get("metrics_num_episodes_for_smoothing", DEFAULT_SMOOTHING)))
        frame.insert(0, "seed", sections.get("debugging", {}).get("seed"))
        frame.insert(0, "setting", setting)
        frame.insert(0, "method", trial["label"])
        frame.insert(0, "env", sections.get("environment", {}).get("env"))
        frame.insert(0, "trial", os.path.basename(trial_dir))
        frames.append(frame)
    if not frames:
        return pd.DataFrame(columns=["trial", "env", "method", "setting", "seed", "smoothing", *COLUMNS.values()])
    return pd.concat(frames, ignore_index=True)


def _read_results(path: str) -> list[dict]:
    """The curve columns of Tune's ``result.json`` (one JSON object per line).

    Not ``progress.csv``: Tune fixes its columns at the first result, and the first
    iterations of an RL run often have no finished episode, hence no return column.
    A trial resumed from a checkpoint (``--resume``) appends the iterations after that
    checkpoint again: for each iteration the last result written is kept (the run that
    continued), in iteration order.
    """
    if not os.path.isfile(path):
        return []
    rows = []
    with open(path) as handle:
        for line in handle:
            if not line.strip():
                continue
            try:
                result = json.loads(line)
            except json.JSONDecodeError:
                continue  # a trial killed mid-write leaves a partial line (a resumed one writes on after it)
            row = {}
            for key, column in COLUMNS.items():
                value = result
                for part in key.split("/"):
                    value = value.get(part) if isinstance(value, dict) else None
                row[column] = value
            rows.append(row)
    if any(row["iteration"] is None for row in rows):
        return rows
    latest = {row["iteration"]: row for row in rows}  # later lines win
    return [latest[i] for i in sorted(latest)]


def _row_name(method: str, setting: str) -> str:
    return f"{method} ({setting})" if setting else method


def final_table(curves, value: str = "extrinsic_return"):
    """(numeric table, display table): mean and std over seeds of each trial's last value."""
    if value not in curves.columns or curves[value].dropna().empty:
        return None, None
    last = curves.dropna(subset=[value]).sort_values("iteration").groupby("trial").tail(1)
    last = last.assign(row=[_row_name(m, s) for m, s in zip(last["method"], last["setting"])])
    stats = last.groupby(["row", "env"])[value].agg(["mean", "std", "count"]).reset_index()
    stats["std"] = stats["std"].fillna(0.0)
    display = stats.assign(cell=[f"{m:.2f} ± {s:.2f} (n={int(n)})" for m, s, n in zip(stats["mean"], stats["std"], stats["count"])])
    display = display.pivot(index="row", columns="env", values="cell").fillna("—")
    display.index.name = "method / setting"
    return stats, display


def _markdown(display) -> str:
    header = "| " + " | ".join([display.index.name, *map(str, display.columns)]) + " |"
    rule = "|" + "---|" * (len(display.columns) + 1)
    rows = ["| " + " | ".join([str(index), *map(str, row)]) + " |" for index, row in zip(display.index, display.values)]
    return "\n".join([header, rule, *rows])


def _plot(curves, path: str) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    if "extrinsic_return" not in curves.columns:
        return  # no episode finished yet
    data = curves.dropna(subset=["extrinsic_return"])
    envs = sorted(data["env"].dropna().unique())
    if not envs:
        return
    fig, axes = plt.subplots(1, len(envs), figsize=(5 * len(envs), 3.6), squeeze=False)
    for ax, env in zip(axes[0], envs):
        for (method, setting), group in data[data["env"] == env].groupby(["method", "setting"]):
            trials = [g.sort_values("env_steps") for _, g in group.groupby("trial")]
            horizon = min(t["env_steps"].max() for t in trials)
            grid = np.linspace(min(t["env_steps"].min() for t in trials), horizon, 50)
            ys = np.array([np.interp(grid, t["env_steps"], t["extrinsic_return"]) for t in trials])
            mean, std = ys.mean(axis=0), ys.std(axis=0)
            ax.plot(grid, mean, label=_row_name(method, setting))
            ax.fill_between(grid, mean - std, mean + std, alpha=0.2)
        ax.set_title(env)
        ax.set_xlabel("env steps")
        ax.set_ylabel(f"extrinsic return (mean of last {_smoothing_text(data)})")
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


def write_report(experiment_dir: str, out_dir: Optional[str] = None) -> Report:
    """Write curves, tables and figure for ``experiment_dir``; works on partial sweeps."""
    curves = collect_curves(experiment_dir)
    out_dir = out_dir or os.path.join(experiment_dir, "report")
    os.makedirs(out_dir, exist_ok=True)
    curves.to_csv(os.path.join(out_dir, "curves.csv"), index=False)
    parts = [f"# {os.path.basename(os.path.normpath(experiment_dir))}: {curves['trial'].nunique()} trial(s) with results"]
    for value, name, title in FINAL_TABLES:
        stats, display = final_table(curves, value)
        if stats is None:
            continue
        stats.to_csv(os.path.join(out_dir, f"{name}.csv"), index=False)
        markdown = f"## {title}\n\nmean ± std over seeds (n = seeds); each trial's value is the mean over its last {_smoothing_text(curves)} (RLlib's `metrics_num_episodes_for_smoothing`).\n\n{_markdown(display)}\n"
        with open(os.path.join(out_dir, f"{name}.md"), "w") as handle:
            handle.write(markdown)
        parts.append(markdown)
    if len(curves):
        _plot(curves, os.path.join(out_dir, "learning_curves.png"))
    return Report(out_dir, "\n\n".join(parts), int(curves["trial"].nunique()) if len(curves) else 0)


def main(argv: Optional[Sequence[str]] = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m rllib_moeguide.tune.report", description="Rebuild tables and figures of a sweep.")
    parser.add_argument("dir", help="sweep directory (OUTPUT/NAME of python -m rllib_moeguide.tune)")
    parser.add_argument("--out", default=None, help="where to write (default: DIR/report)")
    args = parser.parse_args(argv)
    try:
        report = write_report(args.dir, args.out)
    except FileNotFoundError as err:
        print(f"error: {err}", file=sys.stderr)
        return 2
    print(report.summary_markdown)
    print(f"\nwritten to {report.out_dir}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
