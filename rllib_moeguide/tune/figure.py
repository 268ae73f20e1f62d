"""A report's figure ``learning_curves.png``: one panel per env, one line and band per row (method / setting)."""

from __future__ import annotations

import numpy as np

from rllib_moeguide.tune.styles import row_name, row_style
from rllib_moeguide.tune.trial_files import DEFAULT_SMOOTHING

__all__ = ["plot_learning_curves", "smoothing_text"]


def _series(group, trial: str, values) -> tuple:
    """One trial's curve: (env, method, setting, trial, env steps, values) from its rows ``group``."""
    first = group.iloc[0]
    return (
        first["env"],
        first["method"],
        first["setting"],
        trial,
        group["env_steps"].to_numpy(float),
        values.to_numpy(float),
    )


def plot_learning_curves(curves, episodes, path: str, curve_episodes: int) -> None:
    """``learning_curves.png``: per env, each row's mean +- std over seeds of its trials' rolling mean of the last
    ``curve_episodes`` episodes (RLlib's per-iteration means for trials without episode records) against env steps."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    recorded = set(episodes["trial"]) if len(episodes) else set()
    series = []  # (env, method, setting, trial, env_steps, values)
    for trial, group in episodes.groupby("trial") if len(episodes) else []:
        group = group.dropna(subset=["return"])
        if len(group):
            rolling = group["return"].rolling(curve_episodes, min_periods=1).mean()
            series.append(_series(group, trial, rolling))
    if "extrinsic_return" in curves.columns:
        for trial, group in (
            curves[~curves["trial"].isin(recorded)].dropna(subset=["extrinsic_return"]).groupby("trial")
        ):
            group = group.sort_values("env_steps")
            series.append(_series(group, trial, group["extrinsic_return"]))
    envs = sorted({s[0] for s in series if s[0] is not None})
    if not envs:
        return  # no episode finished yet
    # One style per row over the whole figure: a row that some env lacks does not shift the others' colours.
    styles = {row: row_style(i) for i, row in enumerate(sorted({(s[1], s[2]) for s in series}))}
    fig, axes = plt.subplots(1, len(envs), figsize=(5 * len(envs), 3.6), squeeze=False)
    for ax, env in zip(axes[0], envs):
        rows = {}
        for s in series:
            if s[0] == env:
                rows.setdefault((s[1], s[2]), []).append(s)
        for (method, setting), trials in sorted(rows.items()):
            horizon = min(t[4].max() for t in trials)
            grid = np.linspace(min(t[4].min() for t in trials), horizon, 50)
            ys = np.array([np.interp(grid, t[4], t[5]) for t in trials])
            mean, std = ys.mean(axis=0), ys.std(axis=0)
            color, linestyle = styles[(method, setting)]
            ax.plot(
                grid, mean, color=color, linestyle=linestyle, label=f"{row_name(method, setting)} (n={len(trials)})"
            )
            ax.fill_between(grid, mean - std, mean + std, color=color, alpha=0.2)
        ax.set_title(env)
        ax.set_xlabel("env steps")
        what = (
            f"rolling mean of its last {curve_episodes} episodes"
            if recorded
            else f"RLlib per-iteration mean (window {smoothing_text(curves)})"
        )
        ax.set_ylabel(f"extrinsic return\n({what}; mean ± std over seeds)", fontsize=8)
        ax.grid(alpha=0.3)
    axes[0][0].legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def smoothing_text(curves) -> str:
    windows = sorted({int(w) for w in curves["smoothing"].dropna()}) if "smoothing" in curves else []
    if not windows:
        return f"{DEFAULT_SMOOTHING} episodes"
    return " or ".join(map(str, windows)) + (" episode" if windows == [1] else " episodes")
