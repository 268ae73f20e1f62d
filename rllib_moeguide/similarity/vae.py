"""Variational autoencoder: the alternative similarity model the paper compared against.

The paper found VAEs "generalized too much and struggled to separate expert from
non-expert behavior"; it is here so that comparison can be rerun.

Training minimises, per state, the reconstruction error of a sampled code plus the KL
divergence of the code distribution from N(0, I)::

    mse(decoder(z), x) + kl_weight * KL(q(z|x) || N(0, I)) / obs_dim,   z ~ q(z|x)

(the Gaussian ELBO up to constants, divided by ``obs_dim`` to sit on the same scale as
the per-feature mean squared error). The score ``L(s)`` is the reconstruction error of
the mean code, deterministic like the autoencoders' losses and on the same scale.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import torch

from rllib_moeguide.checks import is_number
from rllib_moeguide.similarity.base import SimilarityModel
from rllib_moeguide.similarity.layers import BatchedMLP
from rllib_moeguide.similarity.mixture import _activation, _positive_int, _widths

__all__ = ["VariationalAutoencoder"]


class VariationalAutoencoder(SimilarityModel):
    """VAE ``d -> hidden -> (mu, log_var) of width bottleneck -> reversed(hidden) -> d``.

    Args:
        obs_dim: Number of features of a state.
        bottleneck: Latent width.
        hidden: Encoder hidden widths (the decoder mirrors them).
        kl_weight: Weight of the KL term (1 is the plain ELBO); must be >= 0.
        activation: ``"relu"``, ``"tanh"`` or ``"elu"``.
        normalize: Standardise inputs on the demonstrations.
    """

    registry_name = "vae"

    def __init__(
        self,
        obs_dim: int,
        bottleneck: int = 4,
        hidden: Sequence[int] = (32,),
        kl_weight: float = 1.0,
        activation: str = "relu",
        normalize: bool = True,
    ) -> None:
        super().__init__(obs_dim, normalize=normalize)
        self.bottleneck = _positive_int("bottleneck", bottleneck)
        self.hidden = _widths("hidden", hidden)
        self.activation = _activation(activation)
        if not is_number(kl_weight) or kl_weight < 0:
            raise ValueError(f"kl_weight must be a finite number >= 0, got {kl_weight!r}")
        self.kl_weight = float(kl_weight)
        d = self.obs_dim
        self.encoder = BatchedMLP(1, (d, *self.hidden, 2 * self.bottleneck), activation)
        self.decoder = BatchedMLP(1, (self.bottleneck, *reversed(self.hidden), d), activation)

    def hparams(self) -> dict[str, Any]:
        return {
            "obs_dim": self.obs_dim,
            "bottleneck": self.bottleneck,
            "hidden": list(self.hidden),
            "kl_weight": self.kl_weight,
            "activation": self.activation,
            "normalize": self.normalizer.enabled,
        }

    def reset_parameters(self, generator: torch.Generator | None = None) -> None:
        self.encoder.reset_parameters(generator)
        self.decoder.reset_parameters(generator)

    def encode(self, x: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        """``(batch, d) -> (mu, log_var)``, each ``(batch, bottleneck)``."""
        mu, log_var = self.encoder(x)[0].chunk(2, dim=-1)
        return mu, log_var.clamp(-20.0, 10.0)

    def reconstruct(self, x: torch.Tensor) -> torch.Tensor:
        mu, _ = self.encode(x)
        return self.decoder(mu)[0]

    def training_loss(self, x: torch.Tensor, mask: torch.Tensor | None, generator: torch.Generator) -> torch.Tensor:
        mu, log_var = self.encode(x)
        eps = torch.randn(mu.shape, generator=generator, dtype=mu.dtype)
        z = mu + torch.exp(0.5 * log_var) * eps
        err = (self.decoder(z)[0] - x).square()
        recon = err.mean() if mask is None else (err * mask).sum() / mask.sum()
        kl = 0.5 * (mu.square() + log_var.exp() - 1.0 - log_var).sum(dim=1).mean()
        return recon + self.kl_weight * kl / self.obs_dim
