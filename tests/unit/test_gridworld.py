"""Gridworld env and the exploration study."""

import numpy as np
import pytest

from rllib_moeguide.envs.gridworld import GridWorld
from rllib_moeguide.tools.gridworld import EXPLORERS, demonstration_cells, explore


def test_layout_is_a_function_of_the_seed_and_connected():
    a, b, c = GridWorld(15, 0.3, seed=4), GridWorld(15, 0.3, seed=4), GridWorld(15, 0.3, seed=5)
    assert np.array_equal(a.walls, b.walls) and not np.array_equal(a.walls, c.walls)
    path = a.shortest_path()
    assert path[0] == a.start and path[-1] == a.goal
    assert all(abs(p[0] - q[0]) + abs(p[1] - q[1]) == 1 for p, q in zip(path, path[1:]))  # 4-connected steps


def test_walls_block_and_goal_ends_the_episode():
    world = GridWorld(6, 0.0, seed=0)
    obs, _ = world.reset(seed=0)
    assert obs.tolist() == [0.0, 0.0]
    assert world.next_cell((0, 0), 0) == (0, 0)  # up, off the grid: stays
    world.walls[0, 1] = True
    assert world.next_cell((0, 0), 3) == (0, 0)  # right, into a wall: stays
    world.cell = (5, 4)
    _, reward, terminated, truncated, _ = world.step(3)
    assert (reward, terminated, truncated) == (1.0, True, False)


def test_bad_arguments():
    with pytest.raises(ValueError, match="size must be an integer >= 4"):
        GridWorld(2)
    with pytest.raises(ValueError, match=r"wall_density must be in \[0, 0.6\)"):
        GridWorld(10, 0.9)
    with pytest.raises(ValueError, match="method must be one of"):
        explore(GridWorld(6, 0.0), "teleport")
    with pytest.raises(ValueError, match="gap must be >= 0"):
        demonstration_cells(GridWorld(6, 0.0), -1)


@pytest.mark.parametrize("method", EXPLORERS)
def test_every_method_explores(method):
    world = GridWorld(10, 0.2, seed=1)
    run = explore(world, method, steps=60, seed=0)
    assert 1 < len(run.path) <= 61 and run.visits.sum() == len(run.path)
    assert 0 < run.coverage(world) <= 1


def test_moe_guide_stays_near_the_demonstration_more_than_random():
    # Measured over 3 layouts (20 x 20, G = 2): MoE-GUIDE ~0.45 of steps near demo cells, random ~0.15.
    moe, rand = [], []
    for seed in range(3):
        world = GridWorld(20, 0.25, seed=seed)
        demo = demonstration_cells(world, 2)
        moe.append(explore(world, "moe_guide", steps=300, demo_cells=demo, seed=seed).near_demo_share())
        rand.append(explore(world, "random", steps=300, demo_cells=demo, seed=seed).near_demo_share())
    assert np.mean(moe) > np.mean(rand) + 0.15


def test_landscape_more_experts_capture_more_of_the_path(tmp_path):
    from rllib_moeguide.tools.gridworld.landscape import expert_path_3d, landscape

    cells = expert_path_3d(8, seed=0, length=30)
    assert cells.min() >= 0 and cells.max() < 8
    one, two = (landscape(cells, 8, n, epochs=800) for n in (1, 2))
    on_path = tuple(cells.T)
    assert np.median(two[on_path]) < np.median(one[on_path])


def test_study_figure_has_a_colour_bar_and_a_legend_of_its_cells():
    import matplotlib

    matplotlib.use("Agg")
    from rllib_moeguide.tools.gridworld.__main__ import panels_figure

    world = GridWorld(10, 0.2, seed=0)
    demo = demonstration_cells(world, 2)
    runs = [
        (world, explore(world, method, steps=50, demo_cells=demo, seed=0), method) for method in ("random", "count")
    ]
    fig = panels_figure(runs, steps=50)
    colour_bars = [ax for ax in fig.axes if ax.get_label() == "<colorbar>"]
    assert len(fig.axes) == 3 and len(colour_bars) == 1  # one shared bar for both panels
    assert colour_bars[0].get_ylabel() == "visits of a cell, log(1 + n)"
    assert [t.get_text() for t in colour_bars[0].get_yticklabels()] == ["0", "1", "10"]  # up to --steps visits
    (legend,) = fig.legends
    assert [t.get_text() for t in legend.get_texts()] == [
        "wall",
        "free, never visited",
        "demonstration state",
        "start",
        "goal",
    ]
    # Both panels share the scale 0 .. log(1 + steps).
    assert {im.get_clim() for ax in fig.axes[:2] for im in ax.get_images()[:1]} == {(0.0, float(np.log1p(50)))}
