"""The longer SparseAnt run: MoE-GUIDE against ER-only at 300k env steps, seeds 0-2, one trial per session.

    python bench/sparse_ant_longer.py [--no-write] [--readme]

The run is pre-registered in bench/RESULTS.md ("SparseAnt-v5, a longer run: pre-registration"): the sparse table's
recipe unchanged at ``--budget 3`` (300k env steps per trial, step schedules scaled to it), six trials run whole one
per session in a fixed order and kept by ``python -m rllib_moeguide.tune.keep`` into ``bench/sparse_ant_300k/trials/``;
its figures are read only once all six are in.

**Until then** this prints which trials are kept (arm, seed, env steps reached) and the two commands of the next one
in the pre-registered order -- and no figure. **Once all six are kept at 300k**, it reads the report
``bench/reproduction.py bench/sparse_ant_300k/trials --name sparse_ant_300k ...`` wrote into ``bench/sparse_ant_300k/``
(it prints that command if the report is missing or older than the trials) and writes

* ``bench/sparse_ant_300k/table.md``: per arm, checkpoints reached per episode over each trial's last 20 episodes
  (mean ± std over seeds 0-2; an episode that fell counts the checkpoints it crossed first) at 300k, beside the same
  arm and seeds at 100k (the sparse table's run,
  ``bench/sparse_reduced_ant/``) and the paper at 1M; Σ R_sim per episode, the share of the last 20 episodes that fell,
  their length and the x they ended at, the furthest x any episode ended at and the seeds that ever reached a
  checkpoint; under it the pre-registered verdict, MoE-GUIDE against ER-only (ahead / within / behind by more than the
  larger std over seeds), at 300k and at 100k;
* ``bench/sparse_ant_300k/learning_curves.png``: both arms' rolling mean of checkpoints per episode over their last
  10 episodes, mean ± std over seeds, to 300k;
* the section "SparseAnt 300k (the longer run)" of ``bench/RESULTS.md`` (and, with ``--readme``, README.md's block
  between ``<!-- sparse-ant-300k-table -->`` markers).

``--trials``, ``--report`` and ``--baseline`` point it at another run's directories (e.g. your own longer run).
"""

from __future__ import annotations

import argparse
import os
import sys

import pandas as pd

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from reduced_table import cell, plot_arms, verdict  # noqa: E402
from results import write_table  # noqa: E402
from rllib_moeguide.tune.summary import format_duration  # noqa: E402
from rllib_moeguide.tune.trial_files import (
    RESULT_FILE,
    env_steps_reached,
    result_lines,
    training_seconds,
    trial_dirs,  # noqa: E402
    trial_meta,
)
from sparse_table import PAPER  # noqa: E402

HERE = os.path.dirname(os.path.abspath(__file__))
ENV = "rllib_moeguide/SparseAnt-v5"
PLANNED = 300_000
#: The sparse table's window (tune_configs/sparse_reduced.yaml's final_episodes), which the pre-registration keeps.
FINAL_EPISODES = 20
ARMS = ("ER-only", "MoE-GUIDE")
#: The pre-registered order, one trial per session (the amendment of 2026-12-20).
PLAN = (("MoE-GUIDE", 0), ("ER-only", 0), ("MoE-GUIDE", 1), ("ER-only", 1), ("MoE-GUIDE", 2), ("ER-only", 2))
TRIALS = os.path.join(HERE, "sparse_ant_300k", "trials")
REPORT = os.path.join(HERE, "sparse_ant_300k")
BASELINE = os.path.join(HERE, "sparse_reduced_ant")
SECTION = "SparseAnt 300k (the longer run)"


class PlanError(ValueError):
    """The kept trials are not the pre-registered ones (another env, arm or seed, or one kept twice)."""


def kept_trials(trials_dir: str) -> dict[tuple[str, int], tuple[str, float, float | None]]:
    """(arm, seed) -> (trial directory name, env steps reached, seconds in its training iterations or None if not kept)
    of every trial kept in ``trials_dir`` (none if it is missing).

    Raises:
        PlanError: a kept trial is not one of :data:`PLAN` on :data:`ENV`, or two are the same arm and seed.
    """
    if not os.path.isdir(trials_dir):
        return {}
    kept: dict[tuple[str, int], tuple[str, float]] = {}
    for trial_dir in trial_dirs(trials_dir):
        meta = trial_meta(trial_dir)
        if meta is None:
            continue
        key = (meta["method"], meta["seed"])
        if meta["env"] != ENV or key not in PLAN:
            raise PlanError(
                f"{trial_dir}: {meta['method']} seed {meta['seed']} on {meta['env']} is not one of the "
                f"pre-registered trials ({', '.join(f'{a} seed {s}' for a, s in PLAN)} on {ENV})"
            )
        if key in kept:
            raise PlanError(f"{trial_dir}: {key[0]} seed {key[1]} is kept twice (also {kept[key][0]}); remove one")
        results = list(result_lines(os.path.join(trial_dir, RESULT_FILE)))
        kept[key] = (meta["trial"], env_steps_reached(results) or 0.0, training_seconds(results))
    return kept


def next_commands(arm: str, seed: int, trials_dir: str) -> list[str]:
    """The run and keep commands of the pre-registered trial ``arm`` / ``seed`` (from the repository's root)."""
    output = f"results/sparse-ant-300k-{'moe' if arm == 'MoE-GUIDE' else 'er'}-s{seed}"
    return [
        f"python -m rllib_moeguide.tune --config tune_configs/sparse_reduced.yaml --env {ENV} --only {arm} "
        f"--seeds {seed} "
        f"--budget 3 --cpus-per-trial 2 --output {output}",
        f"python -m rllib_moeguide.tune.keep {output}/sparse_reduced "
        f"{os.path.relpath(trials_dir, os.path.dirname(HERE))} "
        f"--planned {PLANNED}",
    ]


def progress(kept: dict, trials_dir: str) -> tuple[str, bool]:
    """What is kept in ``trials_dir`` and what runs next (no figure); and whether all of :data:`PLAN` is in at
    :data:`PLANNED` env steps."""
    done = [key for key in PLAN if key in kept and kept[key][1] >= PLANNED]
    lines = [f"{len(done)} of {len(PLAN)} pre-registered trials kept at {PLANNED:,} env steps:"]
    for arm, seed in PLAN:
        if (arm, seed) in kept:
            name, steps, seconds = kept[(arm, seed)]
            state = "kept" if steps >= PLANNED else f"kept SHORT of the plan ({int(steps):,} env steps; rerun it whole)"
            took = "no timing kept" if seconds is None else f"{format_duration(seconds)} of training iterations"
            lines.append(f"  {arm} seed {seed}: {state} -- {name} ({took})")
        else:
            lines.append(f"  {arm} seed {seed}: not run yet")
    complete = len(done) == len(PLAN)
    if not complete:
        arm, seed = next(key for key in PLAN if key not in done)
        lines += [
            f"next: {arm} seed {seed}, alone on the box from a session's first minute (~2 h):",
            *(f"  {c}" for c in next_commands(arm, seed, trials_dir)),
            "No figure is printed before all six are in (the pre-registration).",
        ]
    return "\n".join(lines), complete


def reproduction_command(trials_dir: str) -> str:
    return (
        f"python bench/reproduction.py {os.path.relpath(trials_dir, os.path.dirname(HERE))} --name sparse_ant_300k "
        f"--planned {PLANNED} --final-episodes {FINAL_EPISODES} --every 30000"
    )


def load_report(report_dir: str, kept: dict, trials_dir: str) -> tuple[pd.DataFrame, pd.DataFrame]:
    """The per-trial rows and episode records reproduction.py wrote for exactly the trials kept in ``trials_dir``.

    Raises:
        FileNotFoundError: no report, or one written for other trials or another window (rerun reproduction.py).
    """
    path = os.path.join(report_dir, "final_per_trial.csv")
    if not os.path.isfile(path):
        raise FileNotFoundError(f"{path} does not exist; write the report first: {reproduction_command(trials_dir)}")
    per_trial = pd.read_csv(path)
    names = {name for name, *_ in kept.values()}
    if set(per_trial["trial"]) != names:
        raise FileNotFoundError(
            f"{path} is the report of other trials ({len(per_trial)} rows; the kept trials are "
            f"{sorted(names)}); write it again: {reproduction_command(trials_dir)}"
        )
    windows = set(per_trial["window"].dropna().astype(str)) if "window" in per_trial else set()
    if not windows or not all(w.startswith(f"last {FINAL_EPISODES} ") for w in windows):
        raise FileNotFoundError(
            f"{path}: final window {sorted(windows)}, the pre-registration's is the last "
            f"{FINAL_EPISODES} episodes; write it again: {reproduction_command(trials_dir)}"
        )
    episodes_path = os.path.join(report_dir, "episodes.csv")
    episodes = pd.read_csv(episodes_path) if os.path.isfile(episodes_path) else pd.DataFrame()
    return per_trial, episodes


def table(longer: pd.DataFrame, baseline: pd.DataFrame) -> tuple[str, str, str]:
    """The markdown table, the 300k verdict and the 100k verdict (MoE-GUIDE against ER-only) of the two runs'
    per-trial rows."""
    lines = [
        "| arm | paper 1M (return) | checkpoints per episode, 100k (the sparse table's run) | checkpoints per episode, "
        "300k (the longer run) | Σ R_sim per episode (300k) | fell (last 20, 300k) | episode length (last 20, 300k) | "
        "x at an episode's end (last 20, 300k) | furthest x at an episode's end (300k; first checkpoint at 5) | "
        "seeds that reached a checkpoint (300k) |",
        "|---|---:|---:|---:|---:|---:|---:|---:|---:|---:|",
    ]
    for arm in ARMS:
        long_rows, base_rows = longer[longer["row"] == arm], baseline[baseline["row"] == arm]
        mean, std = PAPER[ENV][arm]
        furthest = long_rows["furthest_x_progress"].dropna()
        hits = int((long_rows["episodes_with_checkpoints"].fillna(0) > 0).sum())
        intrinsic = cell(long_rows["final_intrinsic"].dropna()) if arm != "ER-only" else "–"

        def described(
            column: str, digits: int = 1, rows=long_rows
        ) -> str:  # descriptive columns; absent from older reports
            return cell(rows[column].dropna(), digits=digits) if column in rows else "–"

        lines.append(
            f"| {arm} | {mean:.1f} ± {std:.1f} | {cell(base_rows['final_checkpoints'].dropna(), digits=2)} | "
            f"**{cell(long_rows['final_checkpoints'].dropna(), digits=2)}** | {intrinsic} | "
            f"{cell(long_rows['final_falls'].dropna() * 100)} % | {described('final_length', 0)} | "
            f"{described('final_x_progress', 2)} | {f'{furthest.max():.1f}' if len(furthest) else '–'} | "
            f"{hits} of {len(long_rows)} |"
        )

    def judged(rows: pd.DataFrame) -> str:
        moe = rows[rows["row"] == "MoE-GUIDE"]["final_checkpoints"].dropna()
        er = rows[rows["row"] == "ER-only"]["final_checkpoints"].dropna()
        return verdict(moe, er) if len(moe) > 1 and len(er) > 1 else "–"

    return "\n".join(lines), judged(longer), judged(baseline)


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--trials", default=TRIALS, help="the kept trials (python -m rllib_moeguide.tune.keep's DEST)")
    parser.add_argument(
        "--report",
        default=REPORT,
        help="where bench/reproduction.py wrote their report; table.md and the figure go here",
    )
    parser.add_argument("--baseline", default=BASELINE, help="the same arms' report at 100k (final_per_trial.csv)")
    parser.add_argument("--no-write", action="store_true", help="print only")
    parser.add_argument(
        "--readme",
        action="store_true",
        help="also put the table into README.md between its <!-- sparse-ant-300k-table --> markers",
    )
    args = parser.parse_args(argv)
    try:
        kept = kept_trials(args.trials)
    except PlanError as err:
        print(f"error: {err}", file=sys.stderr)
        return 2
    text, complete = progress(kept, args.trials)
    print(text)
    if not complete:
        return 0
    baseline_path = os.path.join(args.baseline, "final_per_trial.csv")
    try:
        longer, episodes = load_report(args.report, kept, args.trials)
        if not os.path.isfile(baseline_path):
            raise FileNotFoundError(f"--baseline: {baseline_path} does not exist (the 100k report of the same arms)")
    except FileNotFoundError as err:
        print(f"error: {err}", file=sys.stderr)
        return 2
    markdown, at_300k, at_100k = table(longer, pd.read_csv(baseline_path))
    result = (
        f"{markdown}\n\nVerdict (pre-registered; the longer run, {PLANNED:,} env steps, seeds 0-2), MoE-GUIDE against "
        f"ER-only: **{at_300k}** in checkpoints reached per episode over each trial's last {FINAL_EPISODES} episodes "
        f"(at 100k, the sparse table's run: {at_100k})."
    )
    print("\n" + result)
    if args.no_write:
        return 0
    body = (
        f"The longer run, labelled as such (pre-registration above): {ENV}, ER-only and MoE-GUIDE with the sparse "
        f"table's recipe at `--budget 3` ({PLANNED:,} env steps per trial; decay `auto` 0.999996667, β 0.72 at "
        "100k and "
        f"0.37 at 300k; pretraining `auto` 30k env steps; buffer 100k), seeds 0-2, each trial run whole in its own "
        f"session. Each figure: mean ± std over seeds of each trial's mean over its last {FINAL_EPISODES} episodes "
        "(episode records; an episode that fell counts the checkpoints it crossed before the fall, while its "
        "return is "
        f"−1); the 100k column is the sparse table's run of the same arms and "
        f"seeds. Paper: final mean return of its checkpoint reward at 1M, 5 seeds (compare directions, not sizes). "
        f"Figure: `bench/sparse_ant_300k/learning_curves.png`; per trial: `bench/sparse_ant_300k/final_per_trial.csv`."
        f"\n\n{result}"
    )

    def plot(path):
        plot_arms(
            {ENV: episodes},
            "checkpoints",
            path,
            envs=(ENV,),
            arms=ARMS,
            panel_width=6.0,
            ylabel="checkpoints reached per episode\n(last 10 episodes; mean ± std over seeds)",
            title="SparseAnt-v5, the longer run: 300k env steps, seeds 0-2",
            budget=PLANNED,
        )

    write_table(args.report, result, SECTION, body, plot=plot, readme="sparse-ant-300k-table" if args.readme else None)
    return 0


if __name__ == "__main__":
    sys.exit(main())
