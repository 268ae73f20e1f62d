"""The sparse point mazes (rllib_moeguide/PointMaze_*-v0) and their waypoint-planner demonstrations."""

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

import rllib_moeguide.envs  # noqa: F401  (registers the ids)
from rllib_moeguide.demos import rollout
from rllib_moeguide.demos.planner import WaypointPlanner, shortest_path
from rllib_moeguide.envs.maze import GOAL_RADIUS, MAZE_ENVS, MAZES, make_maze

UMAZE = "rllib_moeguide/PointMaze_UMaze-v0"


@pytest.mark.parametrize("env_id", sorted(MAZE_ENVS))
def test_registered_maze_passes_gymnasiums_checker(env_id):
    env = gym.make(env_id)
    try:
        check_env(env.unwrapped if False else env, skip_render_check=True)
        assert env.observation_space.shape == (6,) and env.observation_space.dtype == np.float32
        assert env.spec.max_episode_steps == MAZES[MAZE_ENVS[env_id]][3]
    finally:
        env.close()


def test_start_and_goal_cells_are_fixed_and_the_goal_is_in_the_observation():
    env = make_maze("umaze")
    layout, start, goal, _ = MAZES["umaze"]
    maze = env.unwrapped.maze
    for seed in range(5):
        obs, info = env.reset(seed=seed)
        assert tuple(maze.cell_xy_to_rowcol(obs[:2])) == start
        assert tuple(maze.cell_xy_to_rowcol(obs[4:6])) == goal
        np.testing.assert_allclose(obs[4:6], env.unwrapped.goal, rtol=1e-6)
        assert info["checkpoints_reached"] == 0 and info["distance"] > GOAL_RADIUS


def test_random_actions_rarely_reach_the_goal_and_earn_nothing():
    env = make_maze("umaze")
    env.action_space.seed(0)
    returns = []
    for seed in range(5):
        env.reset(seed=seed)
        total, done = 0.0, False
        while not done:
            _, reward, terminated, truncated, info = env.step(env.action_space.sample())
            assert reward in (0.0, 1.0)
            total += reward
            done = terminated or truncated
        returns.append(total)
    assert sum(returns) == 0.0  # 0 of 100 random episodes reached it when measured


@pytest.mark.parametrize("maze", sorted(MAZES))
def test_planner_reaches_and_holds_the_goal(maze):
    env = make_maze(maze)
    planner = WaypointPlanner()
    obs, _ = env.reset(seed=3)
    planner.reset(env)
    rewards, infos, done = [], [], False
    while not done:
        obs, reward, terminated, truncated, info = env.step(planner.act(obs))
        rewards.append(reward)
        infos.append(info)
        done = terminated or truncated
    first = rewards.index(1.0)  # reached ...
    assert first < 0.5 * len(rewards)
    assert all(r == 1.0 for r in rewards[first + 5 :])  # ... and held: the return counts the steps at the goal
    assert infos[-1]["checkpoints_reached"] == 1


def test_shortest_path_and_its_errors():
    layout = MAZES["umaze"][0]
    assert shortest_path(layout, (3, 1), (1, 1)) == [(3, 1), (3, 2), (3, 3), (2, 3), (1, 3), (1, 2), (1, 1)]
    with pytest.raises(ValueError, match=r"start cell \(0, 0\) is a wall"):
        shortest_path(layout, (0, 0), (1, 1))
    walled = [[1, 1, 1, 1], [1, 0, 1, 1], [1, 1, 0, 1], [1, 1, 1, 1]]
    with pytest.raises(ValueError, match="cannot be reached"):
        shortest_path(walled, (1, 1), (2, 2))


def test_action_repeat_covers_the_same_simulated_time():
    planner = WaypointPlanner()
    firsts = {}
    for repeat in (1, 5):
        env = gym.make(UMAZE, action_repeat=repeat)
        obs, _ = env.reset(seed=0)
        planner.reset(env)
        for step in range(300):
            obs, reward, *_ = env.step(planner.act(obs))
            if reward:
                firsts[repeat] = step
                break
    assert abs(firsts[5] * 5 - firsts[1]) < 15  # same dynamics, acting every 5th simulator step
    with pytest.raises(ValueError, match="action_repeat must be an integer >= 1, got 0"):
        gym.make(UMAZE, action_repeat=0)


def test_bad_maze_settings_are_clear_errors():
    with pytest.raises(ValueError, match=r"unknown maze 'tiny'; known: \['large', 'medium', 'umaze'\]"):
        make_maze("tiny")
    with pytest.raises(ValueError, match="are fixed by the rllib_moeguide maze envs"):
        make_maze("umaze", reward_type="dense")
    with pytest.raises(ValueError, match="max_episode_steps must be an integer >= 1"):
        make_maze("umaze", max_episode_steps=0)


def test_planner_demonstrations_are_reproducible_from_their_seed():
    first = rollout(UMAZE, WaypointPlanner(noise=0.2), episodes=2, seed=7, max_steps=60)
    again = rollout(UMAZE, WaypointPlanner(noise=0.2), episodes=2, seed=7, max_steps=60)
    other = rollout(UMAZE, WaypointPlanner(noise=0.2), episodes=2, seed=8, max_steps=60)
    np.testing.assert_array_equal(first.demos.states, again.demos.states)
    assert first.demos.states.shape == (120, 6)
    assert not np.allclose(first.demos.states, other.demos.states)


def test_planner_refuses_an_env_that_is_not_a_maze():
    env = gym.make("Pendulum-v1")
    env.reset(seed=0)
    with pytest.raises(ValueError, match="needs a Gymnasium-Robotics maze env"):
        WaypointPlanner().reset(env)
    with pytest.raises(ValueError, match="noise must be a finite number >= 0"):
        WaypointPlanner(noise=-1.0)


def test_calibration_knows_the_mazes_velocity_features():
    from rllib_moeguide.envs.reset import velocity_features

    env = make_maze("medium")
    obs, _ = env.reset(seed=0)
    for _ in range(20):
        obs, *_ = env.step(np.array([1.0, 0.5], dtype=np.float32))
    np.testing.assert_allclose(
        obs[velocity_features("rllib_moeguide/PointMaze_Medium-v0")], env.unwrapped.data.qvel, rtol=1e-5
    )
