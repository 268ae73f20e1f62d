"""The few lines a sweep ends with: what ran, the final numbers side by side, what they mean, where the files are.

The tune CLI prints them after the report's tables (``make run`` ends with them)::

    == quickstart: 6 trial(s) finished in 2 min 12 s: 2 method(s)/setting(s) x 3 seed(s), 6,000 env steps each ==
    rllib_moeguide/PointMaze_Medium-v0 -- final extrinsic return (each trial: mean of its last 10 episodes; mean
    ± std over seeds)
      ER-only         0.00 ± 0.00    (n=3)  goal/checkpoints reached per episode 0.00
      MoE-GUIDE      55.10 ± 5.71    (n=3)  goal/checkpoints reached per episode 1.00   vs ER-only: +55.10 = +9.6 std

    What it means:
      ... (the sweep file's reading:)

    Files:
      table       results/quickstart/report/final_extrinsic.md (.csv; per trial: final_per_trial.csv)
      ...

Each row after the first is compared with the first row of its env (the sweep file's first
variant, e.g. ER-only): the difference of the means, in units of the larger of the two
standard deviations over seeds (above 1: a difference beyond seed noise).
The sweep file's ``reading:`` text follows, then the paths of the tables, curves and logs.
"""

from __future__ import annotations

import os

__all__ = ["closing_summary", "format_duration", "compare_rows"]


def format_duration(seconds: float) -> str:
    """``75.2`` -> ``"1 min 15 s"``; under a minute: ``"42 s"``; from an hour on, to the nearest minute
    (``7125`` -> ``"1 h 59 min"``, not the 58 whole minutes it holds)."""
    seconds = int(round(max(0.0, seconds)))
    if seconds >= 3600 - 30:
        hours, minutes = divmod(int(round(seconds / 60)), 60)
        return f"{hours} h {minutes} min"
    minutes, rest = divmod(seconds, 60)
    return f"{minutes} min {rest} s" if minutes else f"{rest} s"


def compare_rows(per_trial):
    """Per env, the rows (method/setting) in sweep order with mean/std/n of their final figures.

    Returns:
        ``{env: [(row, mean, std, n, checkpoints_mean or None), ...]}``; rows in the order of their
        first trial (trial names start with the trial's index, so that is the sweep file's order).
    """
    table: dict[str, list[tuple]] = {}
    known = per_trial.dropna(subset=["final_extrinsic"]).sort_values("trial")
    for env, group in known.groupby("env", sort=False):
        rows = []
        for row in dict.fromkeys(group["row"]):
            values = group.loc[group["row"] == row, "final_extrinsic"].astype(float).to_numpy()
            checkpoints = group.loc[group["row"] == row, "final_checkpoints"].dropna()
            rows.append(
                (
                    row,
                    float(values.mean()),
                    float(values.std(ddof=1)) if len(values) > 1 else 0.0,
                    len(values),
                    float(checkpoints.astype(float).mean()) if len(checkpoints) else None,
                )
            )
        table[env] = rows
    return table


def _vs(base: tuple, row: tuple) -> str:
    diff = row[1] - base[1]
    spread = max(base[2], row[2])
    if base[3] < 2 or row[3] < 2:
        return f"vs {base[0]}: {diff:+.2f} (one seed: no spread to compare with)"
    if spread == 0:
        return f"vs {base[0]}: {diff:+.2f} (every seed alike)"
    return f"vs {base[0]}: {diff:+.2f} = {diff / spread:+.1f} std"


def closing_summary(
    name: str,
    per_trial,
    *,
    experiment: str,
    report_dir: str,
    seconds: float,
    stop_env_steps: int,
    reading: str = "",
    status: str | None = None,
    file_stop_env_steps: int | None = None,
) -> str:
    """The closing lines of a sweep (see the module docstring).

    Args:
        name: The sweep's name.
        per_trial: :func:`rllib_moeguide.tune.report.final_per_trial` of the sweep.
        experiment: The sweep's directory (trial logs under it).
        report_dir: Where the report was written.
        seconds: Wall time of the sweep.
        stop_env_steps: Env steps per trial.
        reading: The sweep file's ``reading:`` text (what the numbers mean, what to run next).
        status: Set when the sweep is partial; stated first.
        file_stop_env_steps: The sweep file's own ``stop_env_steps``; when ``--budget`` made the run
            differ from it, the reading (written for the file's budget) is headed with both.
    """
    rows = per_trial["row"].nunique() if len(per_trial) else 0
    seeds = per_trial["seed"].nunique() if len(per_trial) else 0
    head = (
        f"== {name}: {len(per_trial)} trial(s) "
        + ("ran" if status else "finished")
        + f" in {format_duration(seconds)}: "
        f"{rows} method(s)/setting(s) x {seeds} seed(s), {stop_env_steps:,} env steps each =="
    )
    lines = [head]
    if status:
        lines.append(f"PARTIAL: {status}")
    windows = sorted(set(per_trial["window"].dropna())) if len(per_trial) else []
    window = " or ".join(windows) or "no finished episode"
    for env, table in compare_rows(per_trial).items():
        lines.append(f"{env} -- final extrinsic return (each trial: mean of its {window}; mean ± std over seeds)")
        width = max(len(r[0]) for r in table)
        for i, row in enumerate(table):
            text = f"  {row[0]:<{width}}  {row[1]:9.2f} ± {row[2]:<7.2f} (n={row[3]})"
            if row[4] is not None:
                text += f"  goal/checkpoints reached per episode {row[4]:.2f}"
            if i:
                text += f"   {_vs(table[0], row)}"
            lines.append(text)
    if reading.strip():
        lines += ["", "What it means:"]
        if file_stop_env_steps is not None and file_stop_env_steps != stop_env_steps:
            lines.append(
                f"  (the sweep file's text, written for its {file_stop_env_steps:,} env steps per trial; "
                f"this run: {stop_env_steps:,}, with --budget)"
            )
        lines += ["  " + line for line in reading.strip().splitlines()]
    lines += [
        "",
        "Files:",
        f"  table       {os.path.join(report_dir, 'final_extrinsic.md')} (.csv; per trial: final_per_trial.csv)",
        f"  curves      {os.path.join(report_dir, 'learning_curves.png')}",
        *(
            [
                f"  paths       {os.path.join(report_dir, 'trajectories.png')} (the maze: each trial's final "
                "policy, from the start)"
            ]
            if os.path.isfile(os.path.join(report_dir, "trajectories.png"))
            else []
        ),
        f"  trial logs  {experiment}/<trial>/ (episodes.csv: every episode; result.json: every iteration; "
        "error.txt if it failed)",
    ]
    return "\n".join(lines)
