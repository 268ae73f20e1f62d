"""The closing lines of a sweep (rllib_moeguide.tune.summary): order, comparison with the first row, durations."""

import pandas as pd

from rllib_moeguide.tune.summary import closing_summary, compare_rows, format_duration


def _per_trial(rows):
    columns = [
        "trial",
        "row",
        "env",
        "seed",
        "final_extrinsic",
        "final_intrinsic",
        "final_length",
        "final_checkpoints",
        "episodes",
        "window",
    ]
    return pd.DataFrame([dict(zip(columns, r)) for r in rows], columns=columns)


PER_TRIAL = _per_trial(
    [
        # trial names start with the trial's index: the sweep file's order (ER-only first), not the alphabet
        ("a_00002_MoE_seed0", "MoE-GUIDE", "Maze", 0, 30.0, 90.0, 120, 0.8, 10, "last 10 episodes"),
        ("a_00003_MoE_seed1", "MoE-GUIDE", "Maze", 1, 40.0, 95.0, 120, 0.9, 10, "last 10 episodes"),
        ("a_00000_ER_seed0", "ER-only", "Maze", 0, 0.0, 20.0, 120, 0.0, 10, "last 10 episodes"),
        ("a_00001_ER_seed1", "ER-only", "Maze", 1, 2.0, 25.0, 120, 0.1, 10, "last 10 episodes"),
        ("a_00004_A_seed0", "Alpha", "Maze", 0, 1.0, 0.0, 120, None, 10, "last 10 episodes"),
    ]
)


def test_rows_keep_the_sweep_order_and_their_spread():
    ((env, rows),) = compare_rows(PER_TRIAL).items()
    assert env == "Maze" and [r[0] for r in rows] == ["ER-only", "MoE-GUIDE", "Alpha"]
    er, moe, alpha = rows
    assert er[1:4] == (1.0, pd.Series([0.0, 2.0]).std(), 2) and er[4] == 0.05
    assert moe[1] == 35.0 and alpha[3] == 1 and alpha[4] is None


def test_summary_compares_with_the_first_row_in_stds():
    text = closing_summary(
        "demo",
        PER_TRIAL,
        experiment="/out/demo",
        report_dir="/out/demo/report",
        seconds=201.4,
        stop_env_steps=4800,
        reading="Steps at the goal.\nNext: more.",
    )
    lines = text.splitlines()
    assert (
        lines[0]
        == "== demo: 5 trial(s) finished in 3 min 21 s: 3 method(s)/setting(s) x 2 seed(s), 4,800 env steps each =="
    )
    assert "mean of its last 10 episodes" in lines[1]
    spread = max(pd.Series([0.0, 2.0]).std(), pd.Series([30.0, 40.0]).std())
    assert lines[3].endswith(f"vs ER-only: +34.00 = {34.0 / spread:+.1f} std")
    assert lines[4].endswith("vs ER-only: +0.00 (one seed: no spread to compare with)")
    assert "What it means:\n  Steps at the goal.\n  Next: more." in text
    assert "/out/demo/report/learning_curves.png" in text and text.splitlines()[-1].startswith(
        "  trial logs  /out/demo/<trial>/"
    )


def test_reading_written_for_another_budget_says_so():
    kwargs = dict(experiment="e", report_dir="r", seconds=5, reading="Last 20 episodes at 100k.")
    scaled = closing_summary(
        "demo", PER_TRIAL, stop_env_steps=300000, file_stop_env_steps=100000, **kwargs
    ).splitlines()
    at = scaled.index("What it means:")
    assert (
        scaled[at + 1]
        == ("  (the sweep file's text, written for its 100,000 env steps per trial; this run: 300,000, with --budget)")
        and scaled[at + 2] == "  Last 20 episodes at 100k."
    )
    same = closing_summary("demo", PER_TRIAL, stop_env_steps=100000, file_stop_env_steps=100000, **kwargs).splitlines()
    assert same[same.index("What it means:") + 1] == "  Last 20 episodes at 100k."


def test_partial_sweep_says_so_first():
    text = closing_summary(
        "demo", PER_TRIAL, experiment="e", report_dir="r", seconds=5, stop_env_steps=10, status="partial: 2 of 5"
    )
    assert (
        text.splitlines()[0].startswith("== demo: 5 trial(s) ran in 5 s")
        and text.splitlines()[1] == "PARTIAL: partial: 2 of 5"
    )


def test_format_duration():
    assert [format_duration(s) for s in (0, 42.4, 60, 75.2, 3725)] == [
        "0 s",
        "42 s",
        "1 min 0 s",
        "1 min 15 s",
        "1 h 2 min",
    ]
    # from an hour on, minutes to the nearest (7125 s is 118.75 min), and 59 min 40 s is already an hour
    assert [format_duration(s) for s in (7125, 7311, 3580, 3569)] == [
        "1 h 59 min",
        "2 h 2 min",
        "1 h 0 min",
        "59 min 29 s",
    ]
