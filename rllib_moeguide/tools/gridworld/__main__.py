"""``python -m rllib_moeguide.tools.gridworld methods|gaps|landscape [--out DIR]``: the paper's gridworld
exploration figures.

    python -m rllib_moeguide.tools.gridworld methods --out results/gridworld/   # random, count, ICM, RND,
      MoE-GUIDE side by side
    python -m rllib_moeguide.tools.gridworld gaps --out results/gridworld/ --gaps 0 2 5 10
    python -m rllib_moeguide.tools.gridworld landscape --out results/gridworld/   # 3-D loss landscape, 1/2/5/11 experts

Each writes a PNG (visit heatmap per panel on one colour scale with its colour bar; a legend for walls,
never-visited cells, demonstration states, start and goal; seed 0) and a table over ``--seeds`` layouts+agents
(coverage of free cells, steps to reach the goal, share of steps within one cell of a demonstration state) as CSV
and Markdown, and prints it.
"""

from __future__ import annotations

import argparse
import os
import sys
from collections.abc import Sequence

import numpy as np

from rllib_moeguide.envs.gridworld import GridWorld
from rllib_moeguide.tools.gridworld.exploration import EXPLORERS, demonstration_cells, explore, fit_similarity

#: Colours of the panels' fixed cells (walls; unvisited free cells are the colour map's lowest value).
WALL_COLOUR = "0.6"


def _panel(ax, world: GridWorld, run, title: str, vmax: float):
    """One visit heatmap: log(1 + visits) of free cells on a shared scale, walls grey, markers on top."""
    from matplotlib.colors import ListedColormap

    shown = np.log1p(run.visits.astype(float))
    shown[world.walls] = np.nan
    image = ax.imshow(shown, cmap="magma", vmin=0.0, vmax=vmax, origin="upper")
    ax.imshow(np.where(world.walls, 1.0, np.nan), cmap=ListedColormap([WALL_COLOUR]), vmin=0, vmax=1, origin="upper")
    demo = np.array(run.demo_cells)
    ax.scatter(demo[:, 1], demo[:, 0], s=10, c="tab:blue")
    ax.scatter([world.start[1]], [world.start[0]], marker="*", s=220, c="green", edgecolors="white")
    ax.scatter([world.goal[1]], [world.goal[0]], marker="*", s=220, c="red", edgecolors="white")
    ax.set_title(title, fontsize=9)
    ax.set_xticks([])
    ax.set_yticks([])
    return image


def panels_figure(panels: list, steps: int):
    """The study's figure: one panel per ``(world, run, title)``, a colour bar of visits and a legend of the markers.

    Every panel uses the same colour scale, log(1 + n) for n = 0 .. ``steps`` visits of a cell.
    """
    import matplotlib.pyplot as plt
    from matplotlib.lines import Line2D
    from matplotlib.patches import Patch

    fig, axes = plt.subplots(
        1, len(panels), figsize=(3.2 * len(panels) + 1.2, 4.2), squeeze=False, layout="constrained"
    )
    vmax = float(np.log1p(steps))
    for ax, (world, run, title) in zip(axes[0], panels):
        image = _panel(ax, world, run, title, vmax)
    bar = fig.colorbar(image, ax=axes[0].tolist(), shrink=0.8, label="visits of a cell, log(1 + n)")
    ticks = [n for n in (0, 1, 10, 100, 1000, 10000) if n <= steps]
    bar.set_ticks([float(np.log1p(n)) for n in ticks], labels=[str(n) for n in ticks])
    cmap = image.get_cmap()
    handles = [
        Patch(facecolor=WALL_COLOUR, label="wall"),
        Patch(facecolor=cmap(0.0), edgecolor="0.8", label="free, never visited"),
        Line2D([], [], marker="o", linestyle="", color="tab:blue", markersize=5, label="demonstration state"),
        Line2D([], [], marker="*", linestyle="", color="green", markersize=12, label="start"),
        Line2D([], [], marker="*", linestyle="", color="red", markersize=12, label="goal"),
    ]
    fig.legend(handles=handles, loc="outside lower center", ncol=len(handles), fontsize=8, frameon=False)
    return fig


def _table(rows: list[dict], key: str):
    import pandas as pd

    frame = pd.DataFrame(rows)
    stats = (
        frame.groupby(key)
        .agg(
            coverage_mean=("coverage", "mean"),
            coverage_std=("coverage", "std"),
            reached_goal=("steps_to_goal", lambda s: float(s.notna().mean())),
            steps_to_goal_median=("steps_to_goal", "median"),
            near_demo_mean=("near_demo", "mean"),
            near_demo_std=("near_demo", "std"),
        )
        .reset_index()
    )
    return frame, stats.fillna({"coverage_std": 0.0, "near_demo_std": 0.0})


def _write(out: str, name: str, fig, stats, key: str) -> str:
    os.makedirs(out, exist_ok=True)
    fig.savefig(os.path.join(out, f"{name}.png"), dpi=110)
    stats.to_csv(os.path.join(out, f"{name}.csv"), index=False)
    lines = [
        f"| {key} | coverage | reached goal | steps to goal (median) | steps near demo |",
        "|---|---:|---:|---:|---:|",
    ]
    for _, r in stats.iterrows():
        lines.append(
            f"| {r[key]} | {r.coverage_mean:.2f} ± {r.coverage_std:.2f} | {r.reached_goal:.0%} | "
            f"{r.steps_to_goal_median:.0f} | {r.near_demo_mean:.2f} ± {r.near_demo_std:.2f} |"
        )
    table = "\n".join(lines)
    with open(os.path.join(out, f"{name}.md"), "w") as handle:
        handle.write(table + "\n")
    return table


def main(argv: Sequence[str] | None = None) -> int:
    parser = argparse.ArgumentParser(
        prog="python -m rllib_moeguide.tools.gridworld",
        description=__doc__.split("\n\n")[0],
        formatter_class=argparse.ArgumentDefaultsHelpFormatter,
    )
    parser.add_argument("study", choices=["methods", "gaps", "landscape"])
    parser.add_argument("--out", default=os.path.join("results", "gridworld"), help="output directory (created)")
    parser.add_argument("--size", type=int, default=20, help="grid side")
    parser.add_argument("--walls", type=float, default=0.25, help="wall density")
    parser.add_argument("--steps", type=int, default=400, help="exploration steps per run")
    parser.add_argument("--seeds", type=int, default=5, help="layouts (and agent seeds) in the table")
    parser.add_argument("--gap", type=int, default=2, help="methods: cells skipped between demonstration states (G)")
    parser.add_argument("--gaps", type=int, nargs="+", default=[0, 2, 5, 10], help="gaps: the G values to compare")
    parser.add_argument("--diagonal", action="store_true", help="8 moves instead of 4")
    parser.add_argument("--experts", type=int, nargs="+", default=[1, 2, 5, 11], help="landscape: expert counts (rows)")
    parser.add_argument("--l-max", type=float, default=0.01, help="landscape: L_max of the linear transformation")
    parser.add_argument("--epochs", type=int, default=2000, help="landscape: fit epochs")
    args = parser.parse_args(argv)
    if args.study == "landscape":
        return _landscape(args)
    if args.seeds < 1 or args.steps < 1:
        print(f"error: --seeds and --steps must be >= 1, got {args.seeds}, {args.steps}", file=sys.stderr)
        return 2
    if min(args.gaps + [args.gap]) < 0:
        print(f"error: gaps must be >= 0, got {args.gaps if args.study == 'gaps' else args.gap}", file=sys.stderr)
        return 2
    try:
        worlds = [GridWorld(args.size, args.walls, seed=s, diagonal=args.diagonal) for s in range(args.seeds)]
    except ValueError as err:
        print(f"error: {err}", file=sys.stderr)
        return 2

    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    variants = list(EXPLORERS) if args.study == "methods" else [f"G={g}" for g in args.gaps]
    panels, rows = [], []
    for seed, world in enumerate(worlds):
        for i, variant in enumerate(variants):
            gap = args.gap if args.study == "methods" else args.gaps[i]
            method = variant if args.study == "methods" else "moe_guide"
            demo = demonstration_cells(world, gap)
            model = fit_similarity(world, demo, seed=seed) if method == "moe_guide" else None
            run = explore(world, method, steps=args.steps, demo_cells=demo, seed=seed, model=model)
            rows.append(
                {
                    "variant": variant,
                    "seed": seed,
                    "coverage": run.coverage(world),
                    "steps_to_goal": run.steps_to_goal,
                    "near_demo": run.near_demo_share(),
                }
            )
            if seed == 0:
                panels.append((world, run, f"{variant}" + (f" (G={gap})" if args.study == "methods" else "")))
            print(
                f"seed {seed} {variant:<10} coverage {rows[-1]['coverage']:.2f}  goal {run.steps_to_goal}  "
                f"near demo {rows[-1]['near_demo']:.2f}",
                flush=True,
            )
    fig = panels_figure(panels, args.steps)
    _, stats = _table(rows, "variant")
    stats["variant"] = pd_categorical(stats["variant"], variants)
    stats = stats.sort_values("variant")
    table = _write(args.out, args.study, fig, stats, "variant")
    plt.close(fig)
    print("\n" + table)
    print(f"\nwrote {os.path.join(args.out, args.study)}.png/.csv/.md")
    return 0


def _landscape(args) -> int:
    from rllib_moeguide.tools.gridworld.landscape import expert_path_3d, landscape, plot_landscape

    if args.size < 4 or min(args.experts) < 1 or args.l_max <= 0:
        print(
            f"error: need --size >= 4, --experts >= 1, --l-max > 0; got {args.size}, {args.experts}, {args.l_max}",
            file=sys.stderr,
        )
        return 2
    size = min(args.size, 16)  # size^3 cells are scored per expert count
    cells = expert_path_3d(size, seed=0)
    losses = {}
    for experts in args.experts:
        losses[experts] = landscape(cells, size, experts, epochs=args.epochs)
        near = losses[experts] <= args.l_max
        print(
            f"{experts:>3} expert(s): {near.mean():.1%} of cells below L_max, path cells below: "
            f"{near[tuple(cells.T)].mean():.1%}",
            flush=True,
        )
    slices = sorted({int(z) for z in np.linspace(0, size - 1, 5)})
    os.makedirs(args.out, exist_ok=True)
    target = os.path.join(args.out, "landscape.png")
    plot_landscape(target, cells, losses, args.l_max, slices)
    print(f"wrote {target}")
    return 0


def pd_categorical(values, order):
    import pandas as pd

    return pd.Categorical(values, categories=order, ordered=True)


if __name__ == "__main__":
    sys.exit(main())
