"""The demonstrations shipped in the package load, have the documented shapes and provenance."""

import json
import os

import pytest

from rllib_moeguide.demos import load_demos
from rllib_moeguide.demos.shipped import shipped_demo_path, shipped_demos, shipped_oscillator_params, shipped_tiers

# env -> (obs_dim, episodes): the paper's demonstration counts.
EXPECTED = {
    "Swimmer-v5": (8, 1),
    "Hopper-v5": (11, 4),
    "Walker2d-v5": (17, 10),
    "HalfCheetah-v5": (17, 10),
    "Ant-v5": (105, 10),
    # the point mazes: 10 episodes of the waypoint planner, x, y, vx, vy, goal x, goal y
    "rllib_moeguide/PointMaze_UMaze-v0": (6, 10),
    "rllib_moeguide/PointMaze_Medium-v0": (6, 10),
    "rllib_moeguide/PointMaze_Large-v0": (6, 10),
}


SHIPPED = [(env_id, tier) for env_id in sorted(EXPECTED) for tier in shipped_tiers(env_id) or {"open-loop": None}]


@pytest.mark.parametrize("env_id, tier", SHIPPED)
def test_shipped_demo_loads_with_documented_shape_and_provenance(env_id, tier):
    path = shipped_demo_path(f"{env_id}@{tier}")
    obs_dim, episodes = EXPECTED[env_id]
    demos = load_demos(path)
    assert demos.obs_dim == obs_dim and demos.num_episodes == episodes
    assert os.path.getsize(path) < 1_500_000  # "shipped small": Ant, 10 x 1000 states x 105 features, is the largest
    with open(path + ".json") as handle:
        provenance = json.load(handle)
    assert provenance["env"] == env_id and provenance["episodes"] == episodes and provenance["seed"] == 0
    assert provenance["states"] == len(demos)
    assert "generate" in provenance["command"] and "return_mean" in provenance
    # No machine's absolute paths: the checkpoint, the training log and the command name them relative to the repo.
    text = json.dumps(provenance)
    assert not any(marker in text for marker in ('": "/', ":/", " /")), f"absolute path in {path}.json"
    assert (
        provenance["source"]
        == {"sac": "policy", "open-loop": "open-loop", "open-loop-half": "open-loop", "planner": "planner"}[tier]
    )
    if tier == "sac":  # how good the expert is, and how long it trained, are part of the provenance
        assert provenance["steps_trained"] > 0 and provenance["training"]["minutes"] > 0
        # Sampled actions are the exception, and then the command says so (it regenerates the file: seeded per episode).
        assert ("--stochastic" in provenance["command"]) == (not provenance["deterministic"])


def test_swimmers_imperfect_tier_is_an_oscillator_at_about_half_the_best_return():
    """The imperfect-expert ablation's Swimmer expert: found by `demos search --target-return`, recorded by
    `generate`."""
    tiers = shipped_tiers("Swimmer-v5")
    assert list(tiers) == ["open-loop", "open-loop-half"]  # the best tier stays the default
    with open(tiers["open-loop"] + ".json") as handle:
        best = json.load(handle)
    with open(tiers["open-loop-half"] + ".json") as handle:
        half = json.load(handle)
    assert 0.4 < half["return_mean"] / best["return_mean"] < 0.6
    params_file = half["parameters_from"]
    with open(
        os.path.join(os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__)))), params_file)
    ) as handle:
        search = json.load(handle)
    assert (
        search["target_return"] == pytest.approx(best["return_mean"] / 2, abs=1)
        and "--target-return" in search["command"]
    )
    assert search["params"] == half["oscillator"] and search["generations"] >= 1


def test_sparse_ids_map_to_their_dense_demos():
    assert shipped_demo_path("rllib_moeguide/SparseAnt-v5") == shipped_demo_path("Ant-v5")
    assert set(shipped_demos()) == {
        "swimmer",
        "hopper",
        "walker2d",
        "halfcheetah",
        "ant",
        "pointmaze_umaze",
        "pointmaze_medium",
        "pointmaze_large",
    }
    assert all("open-loop" in tiers for stem, tiers in shipped_demos().items() if not stem.startswith("pointmaze"))


def test_maze_demos_reach_the_goal_and_name_their_version():
    for maze in ("UMaze", "Medium", "Large"):
        path = shipped_demo_path(f"rllib_moeguide/PointMaze_{maze}-v0")
        assert path.endswith(f"pointmaze_{maze.lower()}_planner.npz")
        with open(path + ".json") as handle:
            assert min(json.load(handle)["returns"]) > 100  # steps at the goal: every episode got there and stayed
    with pytest.raises(
        ValueError, match=r"shipped demonstrations are of the v0 envs, not 'rllib_moeguide/PointMaze_UMaze-v3'"
    ):
        shipped_demo_path("rllib_moeguide/PointMaze_UMaze-v3")


def test_tiers_by_name_best_first(tmp_path, monkeypatch):
    from rllib_moeguide.demos import shipped

    returns = {
        "hopper_open_loop.npz": 356.0,
        "hopper_sac.npz": 2900.0,
        "swimmer_open_loop.npz": 346.0,
        "hopper_other.npz": 1e9,
        "ant_sac.npz": -50.0,
        "ant_open_loop.npz": 20.0,
        "pointmaze_umaze_planner.npz": 170.0,
    }
    for name, ret in returns.items():
        (tmp_path / name).write_bytes(b"")
        (tmp_path / (name + ".json")).write_text(json.dumps({"return_mean": ret}))
    (tmp_path / "notes.txt").write_text("")
    monkeypatch.setattr(shipped, "DATA_DIR", str(tmp_path))
    found = shipped.shipped_demos()
    assert found == {
        "hopper": {"sac": str(tmp_path / "hopper_sac.npz"), "open-loop": str(tmp_path / "hopper_open_loop.npz")},
        "swimmer": {"open-loop": str(tmp_path / "swimmer_open_loop.npz")},
        "ant": {"open-loop": str(tmp_path / "ant_open_loop.npz"), "sac": str(tmp_path / "ant_sac.npz")},
        "pointmaze_umaze": {"planner": str(tmp_path / "pointmaze_umaze_planner.npz")},  # a stem with "_" in it
    }
    # The default tier is the one with the highest return in its provenance, whatever its kind.
    assert list(found["hopper"]) == ["sac", "open-loop"] and list(found["ant"]) == ["open-loop", "sac"]
    assert shipped.shipped_demo_path("Hopper-v5") == str(tmp_path / "hopper_sac.npz")
    assert shipped.shipped_demo_path("Ant-v5") == str(tmp_path / "ant_open_loop.npz")
    assert shipped.shipped_demo_path("Hopper-v5@open-loop") == str(tmp_path / "hopper_open_loop.npz")
    assert shipped.shipped_demo_path("rllib_moeguide/SparseSwimmer-v5") == str(tmp_path / "swimmer_open_loop.npz")
    with pytest.raises(
        ValueError, match=r"no shipped 'sac' demonstrations for 'Swimmer-v5'; its tiers: \['open-loop'\]"
    ):
        shipped.shipped_demo_path("Swimmer-v5@sac")


def test_unknown_env_is_a_clear_error():
    with pytest.raises(ValueError, match="no shipped demonstrations for 'Humanoid-v5'; available"):
        shipped_demo_path("Humanoid-v5")
    with pytest.raises(ValueError, match="no shipped oscillator parameters for 'Humanoid-v5'"):
        shipped_oscillator_params("Humanoid-v5")


def test_swimmer_demo_is_near_the_papers_expert():
    with open(shipped_demo_path("Swimmer-v5") + ".json") as handle:
        assert json.load(handle)["return_mean"] > 330  # paper's expert: 359.5


def test_shipped_prefix_in_load_demos():
    demos = load_demos("shipped:Hopper-v5", gap=5)
    assert demos.obs_dim == 11 and demos.num_episodes == 4
    assert load_demos("shipped:Hopper-v5@open-loop").source == shipped_demo_path("Hopper-v5@open-loop")


def test_docs_table_matches_the_provenance_files():
    import importlib.util

    root = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
    spec = importlib.util.spec_from_file_location("shipped_table", os.path.join(root, "ci", "shipped_table.py"))
    table = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(table)
    written = table.written()
    assert written, "no page holds the shipped-table block"
    for page, lines in written.items():
        assert lines == table.table_lines(), f"{page} is stale: run python ci/shipped_table.py --write"
