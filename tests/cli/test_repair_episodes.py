"""`ci/repair_episodes.py`: a resumed trial's lost first-leg records come back before the resumed run's, once."""

import os

from rllib_moeguide.tune.episodes import append_episodes, read_episodes

from .forked import run_forked

REPO = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))


def _repair(*args):
    return run_forked(os.path.join(REPO, "ci", "repair_episodes.py"), *args, timeout=60)


def _record(steps):
    return {"env_steps": steps, "return": float(steps), "length": 100}


def test_first_leg_records_are_put_back_before_the_resumed_runs(tmp_path):
    out, staging = tmp_path / "out", tmp_path / "staging"
    for trial in ("t_lost", "t_whole"):
        (out / trial).mkdir(parents=True)
        (out / trial / "params.json").write_text("{}")
    # first leg: iterations 1-3 (its checkpoint at 2); the resumed run repeats 3 and goes on, in a fresh file
    for iteration in (1, 2, 3):
        append_episodes(str(staging / "t_lost"), iteration, float(iteration), [_record(100 * iteration)])
    for iteration in (3, 4):
        append_episodes(str(out / "t_lost"), iteration, 10.0 + iteration, [_record(1000 * iteration)])
    for iteration in (1, 2):
        append_episodes(str(out / "t_whole"), iteration, float(iteration), [_record(100 * iteration)])

    proc = _repair(out, staging, "--dry-run")
    assert proc.returncode == 0, proc.stderr
    assert (
        "t_lost: would put back 2 record(s) of iterations 1-2 before the output's 2 (from iteration 3)" in proc.stdout
    )
    assert [r["env_steps"] for r in read_episodes(str(out / "t_lost"))] == [3000, 4000]  # dry run: unchanged

    proc = _repair(out, staging)
    assert proc.returncode == 0, proc.stderr
    assert "t_whole: begins at iteration 1: nothing lost" in proc.stdout
    rows = read_episodes(str(out / "t_lost"))
    assert [(r["training_iteration"], r["env_steps"]) for r in rows] == [(1, 100), (2, 200), (3, 3000), (4, 4000)]
    assert "begins at iteration 1" in _repair(out, staging).stdout  # a second run changes nothing


def test_bad_directories_are_named(tmp_path):
    proc = _repair(tmp_path / "nowhere", tmp_path)
    assert proc.returncode == 2 and "sweep directory" in proc.stderr and "nowhere" in proc.stderr
    proc = _repair(tmp_path, tmp_path)
    assert proc.returncode == 2 and "has no trial directories" in proc.stderr
