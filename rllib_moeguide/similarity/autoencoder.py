"""A single autoencoder: the one-expert case of :class:`MixtureOfAutoencoders`."""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

from rllib_moeguide.similarity.mixture import MixtureOfAutoencoders

__all__ = ["Autoencoder"]


class Autoencoder(MixtureOfAutoencoders):
    """Autoencoder ``d -> hidden -> bottleneck -> reversed(hidden) -> d``.

    Identical to ``MixtureOfAutoencoders(num_experts=1)`` (which has no gate); the paper's
    Swimmer model is this one (bottleneck 3).

    Args:
        obs_dim: Number of features of a state.
        bottleneck: Width of the code.
        hidden: Encoder hidden widths (the decoder mirrors them).
        activation: ``"relu"``, ``"tanh"`` or ``"elu"``.
        normalize: Standardise inputs on the demonstrations.
    """

    registry_name = "ae"

    def __init__(
        self,
        obs_dim: int,
        bottleneck: int = 4,
        hidden: Sequence[int] = (32,),
        activation: str = "relu",
        normalize: bool = True,
    ) -> None:
        super().__init__(
            obs_dim, num_experts=1, bottleneck=bottleneck, hidden=hidden, activation=activation, normalize=normalize
        )

    def hparams(self) -> dict[str, Any]:
        params = super().hparams()
        del params["num_experts"], params["gate_hidden"]
        return params
