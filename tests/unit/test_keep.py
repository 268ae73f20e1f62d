"""rllib_moeguide.tune.keep: a sweep's records without its checkpoints, reported as the sweep itself is."""

import json
import os
import shutil

import pytest

from rllib_moeguide.tune.episodes import append_episodes
from rllib_moeguide.tune.keep import KeepError, keep_records, main
from rllib_moeguide.tune.report import write_report

ROOT = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
RECORDED = os.path.join(ROOT, "tests", "data", "recorded_sweep")


def _sweep(tmp_path, name="sweep"):
    """The recorded sweep made to look like a real one: a checkpoint, bulky result lines, episode records in one
    trial."""
    sweep = tmp_path / name
    shutil.copytree(RECORDED, sweep)
    trials = sorted(p for p in sweep.iterdir() if p.is_dir())
    for trial in trials:
        path = trial / "result.json"
        lines = [json.loads(line) for line in path.read_text().splitlines() if line.strip()]
        for i, result in enumerate(lines):  # what Tune writes beside the curve columns
            result["learners"] = {"default_policy": {"qf_loss": 1.5, "weights": list(range(200))}}
            result["config"] = {"lr": 3e-4, "train_batch_size": 256}
            result.update(time_this_iter_s=2.5, time_total_s=2.5 * (i + 1), timestamp=1_766_300_000 + 3 * i)
        path.write_text(
            "".join(json.dumps(r) + "\n" for r in lines) + '{"training_iteration": 9, "env_ru'
        )  # a crash's cut
        checkpoint = trial / "checkpoint_000001"
        checkpoint.mkdir()
        (checkpoint / "replay_buffer.pkl").write_bytes(b"\0" * 100_000)
    for i in range(1, 4):
        append_episodes(
            str(trials[1]),
            i,
            float(i),
            [
                {
                    "env_steps": 100 * i,
                    "return": float(i),
                    "length": 100,
                    "intrinsic_return": 2.0 * i,
                    "checkpoints": i % 2,
                    "x_progress": 0.5,
                }
            ],
        )
    return sweep, trials


def test_kept_trials_hold_the_records_not_the_checkpoints_and_report_the_same_tables(tmp_path):
    sweep, trials = _sweep(tmp_path)
    dest = tmp_path / "kept"
    kept = keep_records(str(sweep), str(dest))
    assert [k.trial for k in kept] == [t.name for t in trials]
    for trial in trials:
        names = sorted(os.listdir(dest / trial.name))
        assert "checkpoint_000001" not in names
        assert set(names) <= {"params.json", "result.json", "episodes.csv"}
        assert (dest / trial.name / "params.json").read_bytes() == (trial / "params.json").read_bytes()
        for line in (dest / trial.name / "result.json").read_text().splitlines():
            assert "learners" not in json.loads(line) and "config" not in json.loads(line)
    assert (dest / trials[1].name / "episodes.csv").read_bytes() == (trials[1] / "episodes.csv").read_bytes()
    assert kept[0].bytes_left_out >= 100_000 and kept[0].env_steps == 400.0
    original = write_report(str(sweep), out_dir=str(tmp_path / "r1")).per_trial
    again = write_report(str(dest), out_dir=str(tmp_path / "r2")).per_trial
    assert original.drop(columns="trial").equals(again.drop(columns="trial"))


def test_trials_of_several_runs_kept_into_one_place_are_reported_together(tmp_path):
    dest = tmp_path / "kept"
    first, _ = _sweep(tmp_path, "first")
    keep_records(str(first), str(dest))
    second, trials = _sweep(tmp_path, "second")
    for trial in trials:  # another run's trials: Tune names them with another prefix
        trial.rename(trial.with_name("ab123" + trial.name[5:]))
    keep_records(str(second), str(dest))
    assert write_report(str(dest), out_dir=str(tmp_path / "r")).num_trials == 4


def test_a_trial_kept_before_or_short_of_the_plan_is_refused_and_nothing_is_written(tmp_path):
    sweep, trials = _sweep(tmp_path)
    dest = tmp_path / "kept"
    with pytest.raises(KeepError, match=r"reached 400 of the planned 1,000 env steps.*--partial"):
        keep_records(str(sweep), str(dest), planned=1000)
    assert not dest.exists()
    keep_records(str(sweep), str(dest), planned=1000, partial=True)
    (dest / trials[0].name / "params.json").write_text("{}")
    with pytest.raises(KeepError, match="exists.*--replace"):
        keep_records(str(sweep), str(dest))
    assert (dest / trials[0].name / "params.json").read_text() == "{}"  # untouched
    keep_records(str(sweep), str(dest), replace=True)
    assert (dest / trials[0].name / "params.json").read_bytes() == (trials[0] / "params.json").read_bytes()


def test_env_keeps_one_envs_trials_while_another_envs_trial_is_still_short(tmp_path, capsys):
    sweep, trials = _sweep(tmp_path)
    params = json.loads((trials[1] / "params.json").read_text())
    params["trial"]["sections"]["environment"]["env"] = "HalfCheetah-v5"  # a second env, still running
    (trials[1] / "params.json").write_text(json.dumps(params))
    dest = tmp_path / "kept"
    with pytest.raises(KeepError, match="reached 400 of the planned 1,000"):
        keep_records(str(sweep), str(dest), planned=1000)  # every env: the short trial is refused
    refusal = "no trial on env 'Hopper-v5'; its trials are on 'HalfCheetah-v5', 'Swimmer-v5'"
    with pytest.raises(KeepError, match=refusal):
        keep_records(str(sweep), str(dest), envs=["Hopper-v5"])
    assert not dest.exists()
    (trials[1] / "result.json").write_text("")  # the HalfCheetah trial has no result yet
    kept = keep_records(str(sweep), str(dest), planned=400, envs=["Swimmer-v5"])
    assert [k.trial for k in kept] == [trials[0].name] and sorted(p.name for p in dest.iterdir()) == [trials[0].name]
    assert main([str(sweep), str(tmp_path / "hc"), "--env", "HalfCheetah-v5", "--planned", "400"]) == 2
    assert "reached 0 of the planned 400" in capsys.readouterr().err  # its own env's trials are still checked
    assert main([str(sweep), str(tmp_path / "sw"), "--env", "Swimmer-v5", "--planned", "400"]) == 0
    assert "1 trial(s) kept;" in capsys.readouterr().out


def test_the_command_names_a_bad_directory_and_a_bad_plan(tmp_path, capsys):
    assert main([str(tmp_path / "nowhere"), str(tmp_path / "kept")]) == 2
    assert "nowhere" in capsys.readouterr().err
    assert main([str(tmp_path), str(tmp_path / "kept")]) == 2
    assert "no sweep trial here" in capsys.readouterr().err
    sweep, _ = _sweep(tmp_path)
    assert main([str(sweep), str(tmp_path / "kept"), "--planned", "0"]) == 2
    assert "--planned must be >= 1" in capsys.readouterr().err
    assert main([str(sweep), str(tmp_path / "kept"), "--planned", "400"]) == 0
    out = capsys.readouterr().out
    assert "2 trial(s) kept;" in out and "kept holds 2 --" in out and "400 env steps" in out
    kept = tmp_path / "kept"
    first = sorted(kept.iterdir())[0]
    shutil.copytree(first, kept / ("other_" + first.name))  # a trial an earlier sweep kept there
    assert main([str(sweep), str(kept), "--planned", "400", "--replace"]) == 0
    assert "2 trial(s) kept;" in (out := capsys.readouterr().out) and "kept holds 3 --" in out  # all it holds


def test_a_resumed_trials_repeated_iterations_are_kept_as_written_and_reported_as_the_last_of_each(tmp_path):
    """--resume appends the iterations after its checkpoint again; the report takes the last line of each iteration."""
    sweep, trials = _sweep(tmp_path)
    path = trials[0] / "result.json"
    whole = [json.loads(line) for line in path.read_text().splitlines()[:-1]]  # without the crash's cut line
    again = dict(whole[-1], env_runners=dict(whole[-1]["env_runners"], episode_return_mean=123.0))
    path.write_text(path.read_text() + "\n" + json.dumps(again) + "\n")  # the resumed run's line after the cut one
    kept = keep_records(str(sweep), str(tmp_path / "kept"))
    assert kept[0].iterations == len(whole) + 1
    original = write_report(str(sweep), out_dir=str(tmp_path / "r1"))
    copy = write_report(str(tmp_path / "kept"), out_dir=str(tmp_path / "r2"))
    assert original.per_trial.drop(columns="trial").equals(copy.per_trial.drop(columns="trial"))
    from rllib_moeguide.tune.trial_files import read_results

    rows = read_results(str(tmp_path / "kept" / trials[0].name / "result.json"))
    assert len(rows) == len(whole) and rows[-1]["extrinsic_return"] == 123.0


def test_env_steps_reached_is_a_trials_furthest_result_or_none_before_its_first(tmp_path):
    """The one measure keep's --planned check and the longer run's progress take (not the last line: a resumed
    trial's repeat)."""
    from rllib_moeguide.tune.trial_files import env_steps_reached, result_lines

    sweep, trials = _sweep(tmp_path)
    path = trials[0] / "result.json"
    assert env_steps_reached(result_lines(str(path))) == 400.0
    first = json.loads(path.read_text().splitlines()[0])
    path.write_text(
        path.read_text() + "\n" + json.dumps(first) + "\n"
    )  # --resume from the first checkpoint, one line so far
    assert env_steps_reached(result_lines(str(path))) == 400.0
    (trials[1] / "result.json").unlink()  # started, no result yet
    assert env_steps_reached(result_lines(str(trials[1] / "result.json"))) is None


def test_a_kept_trial_keeps_tunes_timing_so_its_run_time_can_be_checked(tmp_path, capsys):
    """time_this_iter_s / time_total_s / timestamp survive the slimming; a resumed iteration's time counts once."""
    from rllib_moeguide.tune.trial_files import TIMING_KEYS, result_lines, training_seconds

    sweep, trials = _sweep(tmp_path)
    path = trials[0] / "result.json"
    whole = [json.loads(line) for line in path.read_text().splitlines()[:-1]]
    path.write_text(
        path.read_text() + "\n" + json.dumps(dict(whole[-1], time_this_iter_s=4.5)) + "\n"
    )  # resumed: last wins
    assert main([str(sweep), str(tmp_path / "kept")]) == 0
    assert len(whole) == 4 and "5 iterations in 12 s of training iterations" in capsys.readouterr().out  # 3 x 2.5 + 4.5
    lines = list(result_lines(str(tmp_path / "kept" / trials[0].name / "result.json")))
    assert all(key in line for line in lines for key in TIMING_KEYS)
    assert [line["timestamp"] for line in lines[:2]] == [w["timestamp"] for w in whole[:2]]
    assert training_seconds(lines) == 12.0
    assert training_seconds([{"training_iteration": 1, "env_runners": {}}]) is None  # kept before timing was kept


def test_episode_rows_carry_the_trial_metadata_then_the_record_columns_with_or_without_records(tmp_path):
    from rllib_moeguide.tune.episodes import COLUMNS
    from rllib_moeguide.tune.report import collect_episodes

    expected = ["trial", "env", "method", "setting", "seed", "episode", *COLUMNS]
    sweep, trials = _sweep(tmp_path)
    rows = collect_episodes(str(sweep))
    assert list(rows.columns) == expected and list(rows["episode"]) == [1, 2, 3]
    assert set(rows["trial"]) == {trials[1].name}  # the one trial with records
    (tmp_path / "empty").mkdir()
    assert list(collect_episodes(str(tmp_path / "empty")).columns) == expected  # the same columns, no rows
