"""`python -m rllib_moeguide.demos`, each run a process of its own (tests/cli/forked.py): generate (with provenance),
info, search, errors."""

import json

import numpy as np
import pytest

from rllib_moeguide.demos import load_demos

from .forked import run_forked


def run(*args):
    return run_forked("-m", "rllib_moeguide.demos", *args, timeout=300)


def test_generate_open_loop_writes_demos_and_provenance(tmp_path):
    out = tmp_path / "swimmer.csv"
    proc = run(
        "generate", "--env", "Swimmer-v5", "--source", "open-loop", "--episodes", "2", "--seed", "3", "--out", str(out)
    )
    assert proc.returncode == 0, proc.stderr
    assert "episode 2/2" in proc.stdout
    demos = load_demos(out)
    assert demos.episode_lengths.tolist() == [1000, 1000] and demos.obs_dim == 8
    provenance = json.loads((tmp_path / "swimmer.csv.json").read_text())
    assert provenance["source"] == "open-loop" and provenance["seed"] == 3 and provenance["episodes"] == 2
    assert provenance["return_mean"] > 300 and len(provenance["returns"]) == 2
    assert "generate --env Swimmer-v5" in provenance["command"] and provenance["date"]


def test_generate_refuses_to_overwrite_and_bad_arguments(tmp_path):
    out = tmp_path / "d.npz"
    out.write_bytes(b"keep me")
    proc = run("generate", "--env", "Swimmer-v5", "--source", "open-loop", "--episodes", "1", "--out", str(out))
    assert proc.returncode == 2 and "exists (use --force" in proc.stderr
    assert out.read_bytes() == b"keep me"
    proc = run(
        "generate", "--env", "Swimmer-v5", "--source", "teleop", "--episodes", "1", "--out", str(tmp_path / "x.npz")
    )
    assert proc.returncode == 2 and "--source 'teleop' is not one of" in proc.stderr
    proc = run(
        "generate", "--env", "Swimmer-v5", "--source", "open-loop", "--episodes", "0", "--out", str(tmp_path / "x.npz")
    )
    assert proc.returncode == 2 and "--episodes must be >= 1" in proc.stderr
    proc = run(
        "generate", "--env", "Swimmer-v5", "--source", "open-loop", "--episodes", "1", "--out", str(tmp_path / "x.txt")
    )
    assert proc.returncode == 2 and "the extension must be one of" in proc.stderr
    proc = run(
        "generate",
        "--env",
        "Hopper-v5",
        "--source",
        "open-loop:nope.json",
        "--episodes",
        "1",
        "--out",
        str(tmp_path / "x.npz"),
    )
    assert proc.returncode == 2 and "parameter file 'nope.json' does not exist" in proc.stderr
    proc = run(
        "generate",
        "--env",
        "Hopper-v5",
        "--source",
        "policy:/no/such/checkpoint",
        "--episodes",
        "1",
        "--out",
        str(tmp_path / "x.npz"),
    )
    assert proc.returncode == 2 and "no RLModule at" in proc.stderr


def test_search_then_generate_from_its_parameters(tmp_path):
    params = tmp_path / "hopper.json"
    proc = run("search", "--env", "Hopper-v5", "--budget", "3", "--episode-steps", "100", "--out", str(params))
    assert proc.returncode == 0, proc.stderr
    found = json.loads(params.read_text())
    assert len(found["params"]["phase"]) == 3 and found["evaluations"] >= 24
    out = tmp_path / "hopper.npz"
    proc = run(
        "generate", "--env", "Hopper-v5", "--source", f"open-loop:{params}", "--episodes", "1", "--out", str(out)
    )
    assert proc.returncode == 0, proc.stderr
    assert load_demos(out).obs_dim == 11


def test_search_for_an_imperfect_expert_of_a_given_return(tmp_path):
    """--target-return: the candidate closest to the target wins, --generations bounds the search (reproducible)."""
    from rllib_moeguide.demos.search import search_oscillator

    params = tmp_path / "swimmer.json"
    argv = [
        "search",
        "--env",
        "Swimmer-v5",
        "--budget",
        "60",
        "--generations",
        "2",
        "--episode-steps",
        "100",
        "--episodes-per-candidate",
        "1",
        "--target-return",
        "10",
        "--out",
        str(params),
    ]
    proc = run(*argv)
    assert proc.returncode == 0, proc.stderr
    assert "closest to a return of 10" in proc.stdout and "(2 generations)" in proc.stdout
    found = json.loads(params.read_text())
    assert found["target_return"] == 10 and found["generations"] == 2 and found["evaluations"] == 48
    assert (
        found["command"].startswith("python -m rllib_moeguide.demos search --env Swimmer-v5")
        and "--target-return 10" in found["command"]
    )
    again = search_oscillator(
        "Swimmer-v5",
        budget_seconds=60,
        max_generations=2,
        episode_steps=100,
        episodes_per_candidate=1,
        target_return=10.0,
    )
    assert again.params == found["params"] and again.best_return == pytest.approx(found["best_return"])
    best = search_oscillator(
        "Swimmer-v5", budget_seconds=60, max_generations=2, episode_steps=100, episodes_per_candidate=1
    )
    assert abs(again.best_return - 10) <= abs(best.best_return - 10)  # the same draws, scored by distance to the target
    proc = run("search", "--env", "Swimmer-v5", "--generations", "0", "--out", str(params))
    assert proc.returncode == 2 and "--generations must be >= 1, got 0" in proc.stderr


def test_info_and_its_errors(tmp_path):
    np.savez(tmp_path / "d.npz", np.zeros((5, 3)))
    proc = run("info", str(tmp_path / "d.npz"))
    assert proc.returncode == 0 and "5 states x 3 features in 1 episode(s)" in proc.stdout
    assert "provenance: none" in proc.stdout
    # A shipped file: how it was made, from its <file>.json.
    proc = run("info", "shipped:Swimmer-v5")
    assert proc.returncode == 0, proc.stderr
    assert "  env: Swimmer-v5" in proc.stdout and "  return_mean: 346.176" in proc.stdout
    assert "  command: python -m rllib_moeguide.demos generate --env Swimmer-v5 --source open-loop" in proc.stdout
    proc = run("info", str(tmp_path / "missing.npz"))
    assert proc.returncode == 2 and "does not exist" in proc.stderr


def test_generate_planner_demos_of_a_maze_reproduces_the_shipped_file(tmp_path):
    """The shipped maze demonstrations are what their provenance command writes (same seed, same states)."""
    from rllib_moeguide.demos.shipped import shipped_demo_path

    out = tmp_path / "umaze.npz"
    proc = run(
        "generate",
        "--env",
        "rllib_moeguide/PointMaze_UMaze-v0",
        "--source",
        "planner",
        "--episodes",
        "10",
        "--seed",
        "0",
        "--out",
        str(out),
    )
    assert proc.returncode == 0, proc.stderr
    np.testing.assert_array_equal(
        load_demos(out).states, load_demos(shipped_demo_path("rllib_moeguide/PointMaze_UMaze-v0")).states
    )
    provenance = json.loads((tmp_path / "umaze.npz.json").read_text())
    assert provenance["source"] == "planner" and provenance["planner"] == {
        "kp": 10.0,
        "kd": 1.0,
        "reach": 0.3,
        "noise": 0.0,
    }
    info = run("info", str(out))
    assert "planner: {'kp': 10.0" in info.stdout and "10 episode(s)" in info.stdout


def test_planner_source_errors_name_the_option(tmp_path):
    proc = run(
        "generate", "--env", "Swimmer-v5", "--source", "planner", "--episodes", "1", "--out", str(tmp_path / "d.npz")
    )
    assert (
        proc.returncode == 2
        and "--source planner plans in the point mazes only" in proc.stderr
        and "Swimmer-v5" in proc.stderr
    )
    proc = run(
        "generate",
        "--env",
        "Swimmer-v5",
        "--source",
        "open-loop",
        "--noise",
        "0.1",
        "--episodes",
        "1",
        "--out",
        str(tmp_path / "d.npz"),
    )
    assert proc.returncode == 2 and "--noise is for --source planner" in proc.stderr
    proc = run(
        "generate",
        "--env",
        "rllib_moeguide/PointMaze_UMaze-v0",
        "--source",
        "planner",
        "--max-steps",
        "0",
        "--episodes",
        "1",
        "--out",
        str(tmp_path / "d.npz"),
    )
    assert proc.returncode == 2 and "--max-steps must be >= 1, got 0" in proc.stderr
    assert not (tmp_path / "d.npz").exists()
