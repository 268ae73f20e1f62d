"""``num_experts="auto"`` / ``bottleneck="auto"``: a model sized to the demonstrations it is given.

The paper's Table 8 gives one model size per env for its full data (HalfCheetah: 4 experts, bottleneck 7). Fitted on
one demonstration (200 states) that model reconstructs its training states to ~0 and held-out ones badly, so the band
calibrated from it pays two thirds of random states (bench/ablations, "1 demonstration"). Here the size is chosen on
the demonstrations alone, by the loss of the states the model was **not** fitted on (the ones the gap held out):

1. with ``num_experts`` fixed (or 1 when both are ``"auto"``), every bottleneck of :data:`BOTTLENECKS` below the
   state's width is fitted with the run's own fit settings; the smallest whose mean held-out loss is within
   :data:`TOLERANCE` of the best is kept;
2. then (``num_experts="auto"``) every expert count of :data:`EXPERTS` at that bottleneck, the smallest within
   tolerance of the best kept.

A one-dimensional search each way, not the full grid: ``len(BOTTLENECKS) + len(EXPERTS) - 1`` fits at most. Each fit
is the full recipe (epochs, lr, seed), because overfitting is what the choice has to see; with a model cache the
candidates are cached like any fit, and the chosen one *is* the run's model when it was fitted on the kept states.
Pure torch + numpy: the caller (:func:`rllib_moeguide.rllib.pieces.resolved_model_size`) splits the data.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from rllib_moeguide.similarity.base import SimilarityModel

__all__ = ["SizeChoice", "choose_size", "BOTTLENECKS", "EXPERTS", "TOLERANCE", "AUTO_SIZE"]

#: The value of ``num_experts`` / ``bottleneck`` that asks for this search.
AUTO_SIZE = "auto"
#: Bottleneck widths tried (the paper's Table 8 spans 3-10), those below the state's width.
BOTTLENECKS = (2, 3, 5, 7, 10)
#: Expert counts tried (the paper's Table 8 spans 1-4).
EXPERTS = (1, 2, 4)
#: A candidate within this share above the best held-out loss counts as "as good" (the smallest such is chosen).
TOLERANCE = 0.1


@dataclass
class SizeChoice:
    """The size ``choose_size`` settled on and every candidate it fitted."""

    num_experts: int
    bottleneck: int
    tolerance: float
    #: One dict per fitted candidate: ``num_experts``, ``bottleneck``, ``held_out_loss``, ``train_loss``, ``seconds``.
    candidates: list[dict[str, Any]] = field(default_factory=list)
    #: The chosen candidate, fitted on the training states (None when the caller fits the final model itself).
    model: SimilarityModel | None = field(default=None, repr=False)

    @property
    def seconds(self) -> float:
        return float(sum(c["seconds"] for c in self.candidates))

    def to_dict(self) -> dict[str, Any]:
        """Plain data (saved in the model's ``fit_info["size_choice"]``, hence in checkpoints)."""
        return {
            "num_experts": self.num_experts,
            "bottleneck": self.bottleneck,
            "tolerance": self.tolerance,
            "candidates": [dict(c) for c in self.candidates],
        }

    def summary(self) -> str:
        tried = ", ".join(
            f"{c['num_experts']}x{c['bottleneck']} {c['held_out_loss']:.4g}" + (" (cached)" if c.get("cached") else "")
            for c in self.candidates
        )
        return (
            f"model size auto -> {self.num_experts} expert(s), bottleneck {self.bottleneck}: the smallest within "
            f"{self.tolerance:.0%} of the best mean held-out loss (experts x bottleneck: loss -- {tried}; "
            f"{len(self.candidates)} fits, {self.seconds:.1f} s)"
        )


def choose_size(
    make: Callable[[int, int], SimilarityModel],
    fit: Callable[[SimilarityModel], SimilarityModel],
    held_out: np.ndarray,
    *,
    num_experts: int | str,
    bottleneck: int | str,
    width: int,
    tolerance: float = TOLERANCE,
    log: Callable[[str], None] | None = None,
) -> SizeChoice:
    """Search the size as the module docstring says.

    Args:
        make: ``(num_experts, bottleneck) -> unfitted model``.
        fit: Fits a model on the training states (and returns it; may come from a cache).
        held_out: ``(n, width)`` states the fits never see; their mean loss ranks the candidates.
        num_experts: A number, or ``"auto"``.
        bottleneck: A number, or ``"auto"``.
        width: The states' width (bottlenecks at or above it are not tried).
        tolerance: See :data:`TOLERANCE`.
        log: Called with a line per candidate (progress on a slow fit).
    """
    if AUTO_SIZE not in (num_experts, bottleneck):
        raise ValueError("choose_size: neither num_experts nor bottleneck is 'auto'")
    if len(held_out) == 0:
        raise ValueError("choose_size: no held-out states to rank the candidate sizes by")
    fitted: dict[tuple[int, int], tuple[SimilarityModel, dict]] = {}

    def candidate(n: int, b: int) -> dict:
        if (n, b) not in fitted:
            start = time.perf_counter()
            model = fit(make(n, b))
            seconds = time.perf_counter() - start
            row = {
                "num_experts": n,
                "bottleneck": b,
                "held_out_loss": float(np.mean(model.loss(held_out))),
                "train_loss": float(model.fit_info.get("final_loss", float("nan"))),
                "seconds": round(seconds, 2),
            }
            fitted[(n, b)] = (model, row)
            if log is not None:
                loss = row["held_out_loss"]
                log(f"size auto: {n} expert(s) x bottleneck {b}: held-out loss {loss:.4g} ({seconds:.1f} s)")
        return fitted[(n, b)][1]

    def smallest_good(rows: list[dict]) -> dict:
        best = min(row["held_out_loss"] for row in rows)
        return next(row for row in rows if row["held_out_loss"] <= best * (1 + tolerance) + 1e-12)

    experts = 1 if num_experts == AUTO_SIZE else int(num_experts)
    if bottleneck == AUTO_SIZE:
        widths = [b for b in BOTTLENECKS if b < width] or [max(1, width - 1)]
        chosen_b = smallest_good([candidate(experts, b) for b in widths])["bottleneck"]
    else:
        chosen_b = int(bottleneck)
    if num_experts == AUTO_SIZE:
        chosen_n = smallest_good([candidate(n, chosen_b) for n in EXPERTS])["num_experts"]
    else:
        chosen_n = experts
    candidate(chosen_n, chosen_b)
    return SizeChoice(
        num_experts=chosen_n,
        bottleneck=chosen_b,
        tolerance=tolerance,
        candidates=[row for _, row in fitted.values()],
        model=fitted[(chosen_n, chosen_b)][0],
    )
