"""Does the gap (or the frame offset) land on the demonstrations' own period?

A periodic gait sampled every ``gap`` steps with ``gap`` near its period keeps nearly one phase of it: HalfCheetah-v5's
shipped expert runs a gait of ~5 env steps, and keeping every 5th state of an episode keeps ~68 % of the posture
variance of all its states (Swimmer, Hopper, Walker2d, Ant ~100 %; measured with this module,
bench/ablations/README.md). One such demonstration is close to one pose, and a band fitted on it generalises to
nothing. A frame offset ``k`` on the period is the same trap for stacked states: ``s_t - s_{t-k}`` is ~0 along the
gait, so the change says nothing.

Two measures, on the posture features (the observed joint positions: the features before the velocities when the env's
layout is known, else every observed feature), each standardised by its spread over all states so every feature counts
alike:

* :func:`kept_variance_share` -- per episode, total variance of the states a gap keeps / of all its states, averaged
  over episodes (1: the gap loses nothing of the spread; < :data:`ALIASING_SHARE`: aliased; per episode because one
  episode is what a user with one demonstration has, and phases differ between episodes);
* :func:`change_energy` -- mean squared change over ``j`` env steps, ``E(j)``; an offset aliases when ``E(k)`` has
  fallen back below :data:`ALIASING_SHARE` of the largest ``E(j)``, ``j <= k`` (frames ``k`` apart closer than frames
  fewer steps apart: the motion has come round).

:func:`gap_aliasing` says either in a sentence naming a gap / offset that does not alias. Pure numpy.
"""

from __future__ import annotations

import numpy as np

from rllib_moeguide.demos.io import Demonstrations

__all__ = ["kept_variance_share", "change_energy", "gap_aliasing", "ALIASING_SHARE"]

#: Below this share (of the posture variance a gap keeps, or of the largest change energy at shorter offsets) the gap /
#: offset is said to alias the demonstrations' period. Set after seeing the shipped files' shares at gap 5 (HalfCheetah
#: 0.68 flagged; Swimmer, Hopper, Walker2d, Ant 0.99-1.02 not) and HalfCheetah's change energy at offset 5 (0.20 of
#: that at 3): labelled so, a rule of thumb, not a fit.
ALIASING_SHARE = 0.8


def _posture(demos: Demonstrations, velocities: slice | None) -> tuple[list[np.ndarray], np.ndarray]:
    """The episodes' posture features, standardised over all states, and which columns those are."""
    columns = np.setdiff1d(np.arange(demos.obs_dim), list(demos.unobserved))
    if velocities is not None:
        columns = columns[columns < (velocities.start or 0)]
    states = demos.states[:, columns].astype(np.float64)
    std = np.nanstd(states, axis=0)
    keep = np.isfinite(std) & (std > 1e-8)
    states = (states[:, keep] - np.nanmean(states[:, keep], axis=0)) / std[keep]
    episodes = np.split(states, np.cumsum(demos.episode_lengths)[:-1])
    return episodes, columns[keep]


def kept_variance_share(demos: Demonstrations, gap: int, velocities: slice | None = None) -> float:
    """Posture variance of every ``gap``-th state of an episode over that of all its states, averaged over the
    episodes long enough to keep two states (NaN-aware; 1.0 when none is)."""
    episodes, columns = _posture(demos, velocities)
    shares = [
        np.nansum(np.nanvar(ep[::gap], axis=0)) / max(np.nansum(np.nanvar(ep, axis=0)), 1e-12)
        for ep in episodes
        if len(ep) >= 2 * gap
    ]
    if not columns.size or not shares:
        return 1.0
    return float(np.mean(shares))


def change_energy(demos: Demonstrations, offset: int, velocities: slice | None = None) -> float:
    """Mean squared posture change over ``offset`` rows, ``E(offset)``, within episodes (standardised units)."""
    episodes, columns = _posture(demos, velocities)
    changes = [ep[offset:] - ep[:-offset] for ep in episodes if len(ep) > offset]
    if not columns.size or not changes:
        return 0.0
    return float(np.nanmean(np.nansum(np.concatenate(changes) ** 2, axis=1)))


def _share_text(share: float) -> str:
    return f"{share:.0%}"


def gap_aliasing(
    demos: Demonstrations, gap: int, frame_offset: int | None = None, *, velocities: slice | None = None
) -> str | None:
    """A warning when ``gap`` or ``frame_offset`` (env steps; ``demos`` at full rate) aliases the demonstrations'
    period, naming values that do not; None when neither does (or the data are too short to tell)."""
    said = []
    spacing = demos.frame_spacing or 1
    if gap > 1 and int(demos.episode_lengths.max()) > 2 * gap:
        share = kept_variance_share(demos, gap, velocities)
        if share < ALIASING_SHARE:
            better = [
                g
                for g in sorted(range(2, 3 * gap + 1), key=lambda g: (abs(g - gap), g))
                if g != gap and kept_variance_share(demos, g, velocities) >= 0.9
            ][:2]
            said.append(
                f"gap {gap} keeps {_share_text(share)} of the demonstrations' posture variance (all states: 100 %): "
                "it lands on the demonstrations' own period, so each episode is sampled at nearly one phase of its "
                "motion" + (f"; gap {' or '.join(map(str, better))} keeps >= 90 %" if better else "")
            )
    if frame_offset is not None and frame_offset % spacing == 0:
        rows = frame_offset // spacing
        energies = [change_energy(demos, j, velocities) for j in range(1, rows + 1)]
        if rows > 1 and energies[-1] < ALIASING_SHARE * max(energies):
            good = [j * spacing for j, e in enumerate(energies, start=1) if e >= ALIASING_SHARE * max(energies[:j])]
            said.append(
                f"frame_offset {frame_offset}: frames that far apart are closer than frames {good[-1]} env steps apart "
                f"(change {energies[-1] / max(energies):.0%} of the largest at shorter offsets): it lands on the "
                f"motion's period, so the change is ~0 along the gait; frame_offset {good[-1]} does not"
                + ("" if good[-1] == spacing else f" (nor {spacing})")
            )
    if not said:
        return None
    return "; ".join(said)
