"""Region-specific decay of R_sim: the paper's remedy for agents that stay in rewarded states.

The paper's appendix names it: decay the intrinsic reward per state or region, within an
episode (*episodic*) or across all episodes (*lifetime*), while unvisited regions keep their
full reward. Here a state's region is a SimHash (Charikar, 2002; the count-based
exploration of Tang et al., 2017) of the state **standardised with the demonstrations'
mean and std** (the similarity model's own normaliser): the sides of ``bits`` fixed random
hyperplanes, at most ``2**bits`` regions whatever the observation width. A motionless pose
is one region visited every step; swimming, walking or running sweeps through many.

The hyperplanes are offset: unit normals with offsets uniform in ``[-spread, spread]``
(standardised units, default 2: the demonstrations' +-2 std band). Plain SimHash planes all
pass through the origin -- the demonstrations' mean -- so a body that jitters around the mean
state crossed many of them at every step and was a new region almost every step: it kept
91-100 % of its R_sim under either count, and RL agents found exactly that (
``bench/behaviour.py``). With offsets the cells are spread over the demonstrations' range
and such a jitter stays in one or a few (``bench/novelty.py``).

The decay factor of a visit is ``n ** -power`` with ``n`` the region's visit count including
this visit (1 for a first visit; ``power`` 0.5 is the usual ``1/sqrt(n)`` bonus).
:class:`RegionCounts` holds the projection and counts; which counts apply is the replay
buffer's choice (:class:`~rllib_moeguide.rllib.replay.guidance.GuidanceMixin`), one of
:data:`NOVELTY_MODES`:

* ``"episodic"``: visits so far in this episode (the paper's episodic novelty);
* ``"lifetime"``: visits so far in the run (the paper's lifetime novelty);
* ``"recent"``: visits among this episode's last ``window`` steps (:class:`RecentVisits`).
  A periodic gait revisits its regions every period, so episodic counts grow for it as for
  a pose and it keeps little more of its reward than standing still does (Swimmer's
  shipped expert: 31 % against 11 %, ``bench/novelty.py``); a window shorter than the gait's
  period forgets those revisits, while a pose fills the window with one region
  (window 25: the expert keeps 83 %, a zero-action rollout 22 %). A body jittering
  between k regions keeps about ``sqrt(k / window)``, where a count of consecutive stays
  would pay it in full.

Pure numpy.
"""

from __future__ import annotations

from collections import deque
from typing import Any

import numpy as np

from rllib_moeguide.checks import is_int, is_number

__all__ = ["DEFAULT_NOVELTY_WINDOW", "NOVELTY_MODES", "RecentVisits", "RegionCounts", "check_window"]

#: ``.moe_guide(novelty=...)``: counts per episode, over the whole run, or over the episode's last steps.
NOVELTY_MODES = ("episodic", "lifetime", "recent")

#: Hyperplane offsets are uniform in [-DEFAULT_SPREAD, DEFAULT_SPREAD] standardised units (see the module's text).
DEFAULT_SPREAD = 2.0

#: ``.moe_guide(novelty_window=...)``'s default: env steps of the ``"recent"`` window (see the module's text).
DEFAULT_NOVELTY_WINDOW = 25


def check_window(window: Any) -> int:
    """``window`` as an int; ValueError naming ``novelty_window`` unless it is an integer >= 1."""
    if not is_int(window, minimum=1):
        raise ValueError(f"novelty_window must be an integer >= 1 (env steps), got {window!r}")
    return int(window)


class RecentVisits:
    """Visit counts over the last ``window`` steps of one episode (a sliding window, kept across its chunks)."""

    def __init__(self, window: int) -> None:
        self.window = check_window(window)
        self.keys: deque[int] = deque()
        self.counts: dict[int, int] = {}

    def add(self, key: int) -> int:
        """Enter ``key`` (the oldest step leaves a full window); returns its count among the last ``window``
        steps, this one included."""
        if len(self.keys) == self.window:
            old = self.keys.popleft()
            left = self.counts[old] - 1
            if left:
                self.counts[old] = left
            else:
                del self.counts[old]
        self.keys.append(key)
        n = self.counts.get(key, 0) + 1
        self.counts[key] = n
        return n


class RegionCounts:
    """SimHash regions of standardised states and their visit counts.

    Args:
        obs_dim: Observation width ``d``.
        bits: Random hyperplanes (at most ``2**bits`` regions); 1..62.
        power: Decay exponent: a visit's factor is ``n ** -power`` (``> 0``).
        mean, std: ``(d,)`` standardisation (the demonstrations'); None: 0 and 1.
        seed: Seed of the hyperplanes.
        spread: Offsets of the hyperplanes are uniform in ``[-spread, spread]`` (standardised
            units); 0 gives plain SimHash (every plane through the mean).
    """

    def __init__(
        self,
        obs_dim: int,
        *,
        bits: int = 16,
        power: float = 0.5,
        mean: np.ndarray | None = None,
        std: np.ndarray | None = None,
        seed: int = 0,
        spread: float = DEFAULT_SPREAD,
    ) -> None:
        if not is_int(obs_dim, minimum=1):
            raise ValueError(f"RegionCounts: obs_dim must be an integer >= 1, got {obs_dim!r}")
        if not is_int(bits, minimum=1) or bits > 62:
            raise ValueError(f"novelty_bits must be an integer in [1, 62] (at most 2**bits regions), got {bits!r}")
        if not is_number(power, positive=True):
            raise ValueError(
                f"novelty_power must be a finite number > 0 (a visit's factor is n**-power), got {power!r}"
            )
        self.obs_dim, self.bits, self.power = int(obs_dim), int(bits), float(power)
        self.mean = np.zeros(self.obs_dim) if mean is None else np.asarray(mean, dtype=np.float64).reshape(self.obs_dim)
        self.std = np.ones(self.obs_dim) if std is None else np.asarray(std, dtype=np.float64).reshape(self.obs_dim)
        if not is_number(spread) or spread < 0:
            raise ValueError(f"RegionCounts: spread must be a finite number >= 0 (standardised units), got {spread!r}")
        rng = np.random.default_rng(seed)
        projection = rng.normal(size=(self.obs_dim, self.bits))
        self.projection = projection / np.linalg.norm(projection, axis=0)  # unit normals: offsets in standardised units
        self.offsets = rng.uniform(-spread, spread, size=self.bits) if spread > 0 else np.zeros(self.bits)
        self._weights = 1 << np.arange(self.bits, dtype=np.int64)
        #: Visits per region over the whole run (kept in both modes: the regions seen are a metric).
        self.lifetime: dict[int, int] = {}

    def keys(self, states: np.ndarray) -> np.ndarray:
        """``(batch, d) -> (batch,)`` int64 region keys (NaN features count as the mean)."""
        z = (np.asarray(states, dtype=np.float64) - self.mean) / self.std
        z = np.nan_to_num(z, nan=0.0)
        return ((z @ self.projection - self.offsets) > 0).astype(np.int64) @ self._weights

    def visit(self, keys: np.ndarray, counts: dict[int, int] | RecentVisits) -> np.ndarray:
        """Count visits of ``keys`` in order into ``counts`` (and the lifetime table); returns their factors ``n
        ** -power``.

        ``counts``: a dict of visit counts (an episode's, or :attr:`lifetime` itself), or a
        :class:`RecentVisits` window.
        """
        factors = np.empty(len(keys), dtype=np.float64)
        lifetime = self.lifetime
        recent = counts if isinstance(counts, RecentVisits) else None
        for i, key in enumerate(keys.tolist()):
            if recent is not None:
                n = recent.add(key)
            else:
                n = counts.get(key, 0) + 1
                counts[key] = n
            if counts is not lifetime:
                lifetime[key] = lifetime.get(key, 0) + 1
            factors[i] = n**-self.power
        return factors

    @property
    def num_regions(self) -> int:
        """Regions visited so far in the run."""
        return len(self.lifetime)

    def get_state(self) -> dict[str, Any]:
        return {"lifetime": dict(self.lifetime)}

    def set_state(self, state: dict[str, Any]) -> None:
        self.lifetime = {int(k): int(v) for k, v in state["lifetime"].items()}
