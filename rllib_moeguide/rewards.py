"""From similarity-model loss to intrinsic reward, and the decay of its weight.

Two small pieces of the paper's method (Section "Methods"):

* :class:`RewardMapping` is the mapping function ``g(L)`` that turns a per-state
  reconstruction loss ``L`` into the intrinsic reward ``R_sim(s)``::

      g(L) = kappa * clip(f((L - L_min) / (L_max - L_min)), 0, 1)
      f(x) = exp(-s * x)        (kind="exponential", the paper's choice)
      f(x) = 1 - x              (kind="linear")

  States with ``L <= L_min`` are expert-like and get exactly ``kappa``; states with
  ``L >= L_max`` get exactly ``0``. The paper states both ends ("a reward of 0 when the
  loss exceeds a maximum threshold"), but the exponential ``f`` alone never reaches 0
  (``f(1) = exp(-s)``), so the upper end is enforced explicitly. The mapping therefore
  drops by ``kappa * exp(-s)`` at ``L_max``: 2e-9 for the paper's smallest steepness
  (s = 20), below float32 resolution for s >= 100.

* :class:`BetaSchedule` is the weight ``beta_t = beta0 * decay**t`` of the intrinsic
  reward at global environment step ``t``. The paper writes ``beta0 * exp(-lambda t)``
  but its experiments (decay 0.999995 ... 0.999999, "applied at each step, starting
  from 1") use the multiplicative form, which is what ``decay`` means here.

Both are plain numpy, vectorised, and know nothing of torch or Ray.
"""

from __future__ import annotations

import math
from typing import Literal

import numpy as np

__all__ = ["RewardMapping", "BetaSchedule", "MAPPING_KINDS"]

MAPPING_KINDS = ("exponential", "linear")

ArrayLike = float | int | np.ndarray


def _finite_number(name: str, value: float) -> float:
    try:
        number = float(value)
    except (TypeError, ValueError):
        raise ValueError(f"{name} must be a number, got {value!r}") from None
    if not math.isfinite(number):
        raise ValueError(f"{name} must be finite, got {value!r}")
    return number


class RewardMapping:
    """Mapping function ``g(L)`` from similarity loss to intrinsic reward.

    Args:
        l_min: Loss at or below which a state counts as expert-like and receives
            ``scale``. Paper name: ``L_min``.
        l_max: Loss at or above which a state receives 0. Must be > ``l_min``.
            Paper name: ``L_max``.
        steepness: ``s`` in ``f(x) = exp(-s x)``: how fast the reward falls off above
            ``l_min``. Must be > 0. Ignored by ``kind="linear"``.
        scale: ``kappa``, the reward of an expert-like state. Must be >= 0.
        kind: ``"exponential"`` (the paper's choice) or ``"linear"``.

    Example:
        >>> g = RewardMapping(l_min=0.01, l_max=0.1, steepness=20, scale=1)
        >>> g(np.array([0.0, 0.01, 0.1, 1.0])).tolist()
        [1.0, 1.0, 0.0, 0.0]
    """

    def __init__(
        self,
        l_min: float,
        l_max: float,
        steepness: float = 100.0,
        scale: float = 1.0,
        kind: Literal["exponential", "linear"] = "exponential",
    ) -> None:
        l_min = _finite_number("l_min", l_min)
        l_max = _finite_number("l_max", l_max)
        steepness = _finite_number("steepness", steepness)
        scale = _finite_number("scale", scale)
        if not l_min < l_max:
            raise ValueError(f"l_min ({l_min}) must be < l_max ({l_max})")
        if not steepness > 0:
            raise ValueError(f"steepness ({steepness}) must be > 0")
        if not scale >= 0:
            raise ValueError(f"scale ({scale}) must be >= 0")
        if kind not in MAPPING_KINDS:
            raise ValueError(f"kind ({kind!r}) must be one of {list(MAPPING_KINDS)}")
        self.l_min = l_min
        self.l_max = l_max
        self.steepness = steepness
        self.scale = scale
        self.kind = kind

    def __call__(self, loss: ArrayLike) -> np.ndarray:
        """Map losses to rewards.

        Args:
            loss: Per-state losses, any shape (typically ``(batch,)``).

        Returns:
            float32 rewards of the same shape, in ``[0, scale]``.

        Raises:
            ValueError: if any loss is NaN.
        """
        loss = np.asarray(loss, dtype=np.float64)
        if np.isnan(loss).any():
            raise ValueError(
                f"RewardMapping got {int(np.isnan(loss).sum())} NaN loss value(s); "
                "losses must be numbers (check the observations given to the similarity model)"
            )
        x = (loss - self.l_min) / (self.l_max - self.l_min)
        if self.kind == "exponential":
            # Clip x at 0 first: below l_min exp(-s x) would exceed 1 and could overflow.
            f = np.exp(-self.steepness * np.maximum(x, 0.0))
        else:
            f = 1.0 - x
        reward = np.where(loss >= self.l_max, 0.0, self.scale * np.clip(f, 0.0, 1.0))
        return reward.astype(np.float32)

    def to_dict(self) -> dict:
        """The constructor arguments, e.g. for configs and checkpoints."""
        return {
            "l_min": self.l_min,
            "l_max": self.l_max,
            "steepness": self.steepness,
            "scale": self.scale,
            "kind": self.kind,
        }

    def __repr__(self) -> str:
        args = ", ".join(f"{k}={v!r}" for k, v in self.to_dict().items())
        return f"RewardMapping({args})"

    def __eq__(self, other: object) -> bool:
        return isinstance(other, RewardMapping) and self.to_dict() == other.to_dict()


class BetaSchedule:
    """Weight of the intrinsic reward, ``beta_t = beta0 * decay**t``.

    ``t`` is the global environment-step count (every env step decays beta once), so
    transitions sampled from the replay buffer late in training are weighted with the
    current, small beta even if they were collected early.

    Args:
        beta0: Weight at ``t = 0``. Must be >= 0.
        decay: ``lambda`` in ``(0, 1]``; 1 means no decay. The paper uses
            0.999995 ... 0.999999 (half-lives of 139k ... 693k steps).

    Example:
        >>> BetaSchedule(beta0=1.0, decay=0.5)(np.array([0, 1, 2])).tolist()
        [1.0, 0.5, 0.25]
    """

    def __init__(self, beta0: float = 1.0, decay: float = 1.0) -> None:
        beta0 = _finite_number("beta0", beta0)
        decay = _finite_number("decay", decay)
        if not beta0 >= 0:
            raise ValueError(f"beta0 ({beta0}) must be >= 0")
        if not 0 < decay <= 1:
            raise ValueError(f"decay ({decay}) must be in (0, 1]")
        self.beta0 = beta0
        self.decay = decay

    def __call__(self, t: ArrayLike) -> float | np.ndarray:
        """``beta0 * decay**t`` for env step(s) ``t >= 0`` (a float for scalar ``t``)."""
        t_arr = np.asarray(t)
        if t_arr.dtype.kind not in "iuf":
            raise ValueError(f"t must be a number of env steps, got {t!r}")
        if (t_arr < 0).any():
            raise ValueError(f"t ({t}) must be >= 0 (a count of env steps)")
        beta = self.beta0 * np.power(self.decay, t_arr.astype(np.float64))
        return float(beta) if beta.ndim == 0 else beta

    @property
    def half_life(self) -> float:
        """Env steps until beta halves (``inf`` for ``decay == 1``)."""
        if self.decay == 1.0:
            return math.inf
        return math.log(0.5) / math.log(self.decay)

    def to_dict(self) -> dict:
        return {"beta0": self.beta0, "decay": self.decay}

    def __repr__(self) -> str:
        return f"BetaSchedule(beta0={self.beta0!r}, decay={self.decay!r})"

    def __eq__(self, other: object) -> bool:
        return isinstance(other, BetaSchedule) and self.to_dict() == other.to_dict()
