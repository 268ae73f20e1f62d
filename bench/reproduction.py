"""Reduced-budget reproduction: report a (finished or partial) sweep into bench/ and RESULTS.md.

    python bench/reproduction.py SWEEP_DIR [--every 5000] [--planned STEPS] [--name NAME] [--note TEXT] [--no-write]

``SWEEP_DIR`` is a Tune experiment written by ``python -m rllib_moeguide.tune`` (e.g. ``results/repro_swimmer`` from
``tune_configs/repro_swimmer.yaml``). Writes the package's report (``curves.csv``, ``final_*.md``,
``learning_curves.png``) to ``bench/<name>/`` and a section of ``bench/RESULTS.md``: env steps reached per trial,
mean +- std over seeds of the extrinsic and intrinsic return, the episode length and (sparse envs) the checkpoints
reached, every ``--every`` env steps (the learning curves as a table), and the final tables. A partial sweep is
reported as such: the steps reached are stated next to the planned budget. Trials with episode records
(``episodes.csv``) are tabulated from them: at each point, the mean over the last ``--window`` episodes that ended
by then; older runs from RLlib's per-iteration means.
"""

from __future__ import annotations

import argparse
import os
import sys
import tempfile

import numpy as np

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from results import add_note_option, write_section  # noqa: E402

HERE = os.path.dirname(os.path.abspath(__file__))


def _parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("sweep_dir", help="Tune experiment directory (OUTPUT/NAME)")
    parser.add_argument("--every", type=int, default=5000, help="curve table resolution in env steps")
    parser.add_argument(
        "--planned", type=int, help="the sweep file's stop_env_steps (stated next to the steps reached)"
    )
    parser.add_argument(
        "--final-episodes",
        type=int,
        default=None,
        help="final tables over each trial's last N episodes (default: the sweep's)",
    )
    parser.add_argument(
        "--window",
        type=int,
        default=10,
        help="episodes averaged at each point of the curve table (runs with episode records)",
    )
    add_note_option(parser)
    parser.add_argument(
        "--name",
        default=None,
        help="bench/NAME/ and the RESULTS section's name (default: the sweep's directory name), "
        "e.g. one per env of a sweep run env by env",
    )
    parser.add_argument(
        "--no-write", action="store_true", help="print only: neither bench/NAME/ nor bench/RESULTS.md is written"
    )
    return parser


def _cell(at, digits: int) -> str:
    """Mean ± std over seeds of the trials' values (the mean alone for one trial, – for none)."""
    if len(at) > 1:
        return f"{at.mean():.{digits}f} ± {at.std(ddof=1):.{digits}f}"
    return f"{at.mean():.{digits}f}" if len(at) else "–"


def _grid_lines(frame, grid, columns, per_trial, sparse: bool) -> list[str]:
    """A row per (arm, column): ``_cell`` of ``per_trial(records up to each grid point, column)`` (one value per
    trial). ``sparse``: columns and arms may lack values (RLlib's per-iteration curves) -- skip those."""
    lines = []
    for value, label, digits in columns:
        if (sparse and value not in frame) or frame[value].dropna().empty:
            continue
        for row, group in frame.groupby("row"):
            if sparse and group[value].dropna().empty:
                continue
            cells = [
                _cell(per_trial(group[group["env_steps"] <= steps].dropna(subset=[value]), value), digits)
                for steps in grid
            ]
            lines.append(f"| {row} ({label}) | " + " | ".join(cells) + " |")
    return lines


def _curve_lines(curves, grid) -> list[str]:
    """Rows of RLlib's per-iteration means: each trial's last value at or before each grid point."""
    columns = (
        ("extrinsic_return", "extrinsic", 1),
        ("intrinsic_return", "intrinsic", 1),
        ("episode_length", "episode length", 0),
        ("checkpoints_reached", "checkpoints", 1),
    )
    return _grid_lines(
        curves, grid, columns, lambda d, v: d.sort_values("env_steps").groupby("trial").tail(1)[v], sparse=True
    )


def _episode_lines(episodes, grid, window: int) -> list[str]:
    """Rows of the episode records: each trial's mean over its last ``window`` episodes ended by each grid point."""
    columns = (
        ("return", "extrinsic", 1),
        ("intrinsic_return", "intrinsic", 1),
        ("length", "episode length", 0),
        ("checkpoints", "checkpoints", 1),
    )
    return _grid_lines(
        episodes,
        grid,
        columns,
        lambda d, v: d.groupby("trial")[v].apply(lambda s: s.iloc[-window:].mean()),
        sparse=False,
    )


def main() -> int:
    args = _parser().parse_args()

    from rllib_moeguide.tune.figure import smoothing_text as _smoothing_text
    from rllib_moeguide.tune.report import collect_curves, collect_episodes, write_report
    from rllib_moeguide.tune.styles import row_name as _row_name

    name = args.name or os.path.basename(os.path.normpath(args.sweep_dir))
    # --no-write: the report's files go to a scratch directory, so bench/ and RESULTS.md stay as they were
    scratch = tempfile.TemporaryDirectory(prefix="reproduction-") if args.no_write else None
    out_dir = scratch.name if scratch else os.path.join(HERE, name)
    try:
        report = write_report(args.sweep_dir, out_dir=out_dir, final_episodes=args.final_episodes)
        curves = collect_curves(args.sweep_dir)
        several_envs = curves["env"].nunique() > 1  # a sweep over envs: each curve row names its env too

        def rows(frame):
            names = [_row_name(m, s) for m, s in zip(frame["method"], frame["setting"])]
            return [f"{e}: {n}" for e, n in zip(frame["env"], names)] if several_envs else names

        curves = curves.assign(row=rows(curves))
        reached = curves.groupby("trial")["env_steps"].max()
        planned = args.planned
        grid = np.arange(args.every, int(reached.min()) + 1, args.every)
        lines = [
            "| method / setting | " + " | ".join(f"{s // 1000}k" for s in grid) + " |",
            "|---|" + "---:|" * len(grid),
        ]
        episodes = collect_episodes(args.sweep_dir)
        if len(episodes):  # exact: episode records, not RLlib's per-iteration means
            lines += _episode_lines(episodes.assign(row=rows(episodes)), grid, args.window)
            what = (
                f"Mean ± std over seeds of each trial's mean over its last {args.window} episodes that ended "
                "by then (from its"
                " episode records: extrinsic return, Σ R_sim per episode, episode length and, in sparse envs, "
                "checkpoints reached),"
                f" every {args.every} env steps:"
            )
        else:
            lines += _curve_lines(curves, grid)
            what = (
                "Mean ± std over seeds of RLlib's `episode_return_mean` (extrinsic), of Σ R_sim per episode "
                "(intrinsic), of"
                " `episode_len_mean` and, where logged (sparse envs), of the checkpoints reached per episode "
                "-- each RLlib's mean over"
                f" the episodes that ended in one iteration (at most {_smoothing_text(curves)}; this run has "
                "no episode records) --"
                f" every {args.every} env steps:"
            )
        table = "\n".join(lines)
        print(table)
        body = [
            f"Sweep `{name}` ({report.num_trials} trials): env steps reached per trial "
            f"{int(reached.min())}–{int(reached.max())}"
            + (f" of the planned {planned}" if planned else "")
            + ". Files: `bench/"
            + name
            + "/` (curves.csv, final tables, learning_curves.png).",
            "",
            what,
            "",
            table,
            "",
            report.summary_markdown.strip(),
        ]
        if not args.no_write:
            write_section(f"reproduction ({name})", "\n".join(body), notes=args.note)
            print("written to", out_dir)
    finally:  # also on an error: the scratch directory goes at once, not with the interpreter
        if scratch:
            scratch.cleanup()
    return 0


if __name__ == "__main__":
    sys.exit(main())
