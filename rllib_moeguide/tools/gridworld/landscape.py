"""3-D gridworld loss landscape versus the number of experts (paper, "Number of experts", Fig. 5).

An expert path winds through a ``size^3`` grid (seeded: straight runs along random
axes, never leaving the grid). Mixtures with 1, 2, 5 and 11 experts are fitted on its
cells (coordinates in ``[0, 1]^3``); the loss of every cell is shown on ``z`` slices at
fixed intervals after the paper's linear transformation ``min(L / L_max, 1)``, one row
per expert count. More experts condense the low-loss (expert-like) region around the
path, and can also mark far regions as expert-like.
"""

from __future__ import annotations

import numpy as np

from rllib_moeguide.similarity import MixtureOfAutoencoders

__all__ = ["expert_path_3d", "landscape", "plot_landscape"]


def expert_path_3d(size: int = 12, seed: int = 0, length: int = 60) -> np.ndarray:
    """``(n, 3)`` integer cells of a winding path: runs of 3-6 steps along random axes."""
    rng = np.random.default_rng(seed)
    cell = np.array([size // 4] * 3)
    path = [cell.copy()]
    while len(path) < length:
        axis, direction = rng.integers(3), rng.choice([-1, 1])
        for _ in range(rng.integers(3, 7)):
            nxt = cell.copy()
            nxt[axis] += direction
            if not (0 <= nxt[axis] < size):
                break
            cell = nxt
            path.append(cell.copy())
    return np.unique(np.array(path[:length]), axis=0)


def landscape(path: np.ndarray, size: int, num_experts: int, *, epochs: int = 2000, seed: int = 0) -> np.ndarray:
    """Loss of every cell, ``(size, size, size)``, for a mixture fitted on ``path``."""
    scale = max(size - 1, 1)
    model = MixtureOfAutoencoders(3, num_experts=num_experts, bottleneck=1, hidden=(32,), normalize=False)
    model.fit((path / scale).astype(np.float32), epochs=epochs, seed=seed)
    grid = np.stack(np.meshgrid(*[np.arange(size)] * 3, indexing="ij"), axis=-1).reshape(-1, 3)
    return model.loss((grid / scale).astype(np.float32)).reshape(size, size, size)


def plot_landscape(path: str, cells: np.ndarray, losses: dict, l_max: float, slices: list) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    rows, cols = len(losses), len(slices)
    fig, axes = plt.subplots(rows, cols, figsize=(2.2 * cols, 2.2 * rows), squeeze=False)
    for r, (experts, loss) in enumerate(losses.items()):
        for c, z in enumerate(slices):
            ax = axes[r][c]
            image = ax.imshow(np.minimum(loss[:, :, z] / l_max, 1.0), cmap="plasma", vmin=0, vmax=1, origin="lower")
            on_slice = cells[cells[:, 2] == z]
            ax.scatter(on_slice[:, 1], on_slice[:, 0], s=6, c="cyan")
            ax.set_xticks([])
            ax.set_yticks([])
            if r == 0:
                ax.set_title(f"z = {z}", fontsize=9)
            if c == 0:
                ax.set_ylabel(f"{experts} expert(s)", fontsize=9)
    fig.colorbar(image, ax=axes, shrink=0.6, label="min(L / L_max, 1)")
    fig.savefig(path, dpi=100)
    plt.close(fig)
