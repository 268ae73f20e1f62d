"""MoE-GUIDE's similarity model: a mixture of autoencoder experts with a gating network.

    x_hat = sum_i weight_i(x) * expert_i(x),   weight(x) = softmax(gate(x))

Each expert is an autoencoder ``d -> hidden -> bottleneck -> reversed(hidden) -> d``;
the gate is an MLP ``d -> gate_hidden -> num_experts``. Experts and gate are trained
together on the reconstruction error of the mixture, so the gate learns to hand each
region of the demonstrations to the expert that reconstructs it best (paper, Fig. 1).
The experts run as one batched network (see :mod:`.layers`).
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np
import torch

from rllib_moeguide.checks import is_int
from rllib_moeguide.similarity.base import SimilarityModel, _positive_int
from rllib_moeguide.similarity.layers import ACTIVATIONS, BatchedMLP

__all__ = ["MixtureOfAutoencoders"]


def _widths(name: str, value: Any) -> tuple[int, ...]:
    if is_int(value):
        value = (value,)
    try:
        widths = tuple(value)
    except TypeError:
        raise ValueError(f"{name} must be a sequence of layer widths, got {value!r}") from None
    for w in widths:
        _positive_int(f"{name} entries", w)
    return tuple(int(w) for w in widths)


def _activation(value: Any) -> str:
    if value not in ACTIVATIONS:
        raise ValueError(f"activation must be one of {sorted(ACTIVATIONS)}, got {value!r}")
    return value


class MixtureOfAutoencoders(SimilarityModel):
    """Mixture of ``num_experts`` autoencoders weighted by a softmax gate.

    Args:
        obs_dim: Number of features of a state.
        num_experts: ``N``; the paper uses 1-4 (1 is a plain autoencoder, no gate).
        bottleneck: Width of each expert's code; narrow bottlenecks make the model
            selective for expert states (paper: 3 for Swimmer ... 10 for Ant).
        hidden: Widths of the hidden layers of each encoder (the decoder mirrors them).
        gate_hidden: Widths of the gating network's hidden layers.
        activation: ``"relu"``, ``"tanh"`` or ``"elu"``, after every layer except the
            bottleneck and the output.
        normalize: Standardise inputs on the demonstrations (see :class:`SimilarityModel`).

    Example:
        >>> import numpy as np
        >>> states = np.random.default_rng(0).normal(size=(200, 8)).astype("float32")
        >>> model = MixtureOfAutoencoders(obs_dim=8, num_experts=2, bottleneck=3).fit(states, epochs=50)
        >>> model.loss(states[:5]).shape
        (5,)
    """

    registry_name = "moe"

    def __init__(
        self,
        obs_dim: int,
        num_experts: int = 2,
        bottleneck: int = 4,
        hidden: Sequence[int] = (32,),
        gate_hidden: Sequence[int] = (32,),
        activation: str = "relu",
        normalize: bool = True,
    ) -> None:
        super().__init__(obs_dim, normalize=normalize)
        self.num_experts = _positive_int("num_experts", num_experts)
        self.bottleneck = _positive_int("bottleneck", bottleneck)
        self.hidden = _widths("hidden", hidden)
        self.gate_hidden = _widths("gate_hidden", gate_hidden)
        self.activation = _activation(activation)
        d, n = self.obs_dim, self.num_experts
        self.encoder = BatchedMLP(n, (d, *self.hidden, self.bottleneck), activation)
        self.decoder = BatchedMLP(n, (self.bottleneck, *reversed(self.hidden), d), activation)
        # With one expert the softmax weight is identically 1: no gate to train or run.
        self.gate = BatchedMLP(1, (d, *self.gate_hidden, n), activation) if n > 1 else None

    def hparams(self) -> dict[str, Any]:
        return {
            "obs_dim": self.obs_dim,
            "num_experts": self.num_experts,
            "bottleneck": self.bottleneck,
            "hidden": list(self.hidden),
            "gate_hidden": list(self.gate_hidden),
            "activation": self.activation,
            "normalize": self.normalizer.enabled,
        }

    def reset_parameters(self, generator: torch.Generator | None = None) -> None:
        self.encoder.reset_parameters(generator)
        self.decoder.reset_parameters(generator)
        if self.gate is not None:
            self.gate.reset_parameters(generator)

    def expert_reconstructions(self, x: torch.Tensor) -> torch.Tensor:
        """Every expert's reconstruction: ``(batch, d) -> (num_experts, batch, d)``."""
        return self.decoder(self.encoder(x))

    def gate_weights(self, x: torch.Tensor) -> torch.Tensor:
        """Softmax expert weights: ``(batch, d) -> (batch, num_experts)``."""
        if self.gate is None:
            return torch.ones(x.shape[0], 1, dtype=x.dtype)
        return torch.softmax(self.gate(x)[0], dim=-1)

    def reconstruct(self, x: torch.Tensor) -> torch.Tensor:
        recon = self.expert_reconstructions(x)
        if self.gate is None:
            return recon[0]
        weights = self.gate_weights(x)  # (batch, n)
        return (weights.T.unsqueeze(-1) * recon).sum(dim=0)

    def expert_weights(self, states: np.ndarray) -> np.ndarray:
        """Gate weights of raw (unnormalised, NaN-free) states: ``(batch, d) -> (batch, num_experts)``.

        Shows which expert is responsible for which region, e.g. for plots.
        """
        if not self.fitted:
            raise RuntimeError(f"{type(self).__name__}.expert_weights() called before fit() (or load())")
        x = self._check_states(states, "expert_weights()")
        if np.isnan(x).any():
            raise ValueError("expert_weights(): states must not contain NaN")
        with torch.inference_mode():
            return self.gate_weights(self.normalizer(torch.from_numpy(x))).numpy()
