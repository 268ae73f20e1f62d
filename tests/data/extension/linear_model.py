"""A similarity model of a user's own, in one file: a linear autoencoder (PCA-like), selectable as "linear".

Used by the tests of the model registry and of a sweep file's ``imports:`` (tests/unit/test_similarity.py,
tests/cli/test_tune_cli.py); also the README's example of extending the package.
"""

from torch import nn

from rllib_moeguide.similarity import SimilarityModel


class LinearAutoencoder(SimilarityModel):
    """``x -> W_dec (W_enc x + b_enc) + b_dec`` with a ``bottleneck``-wide code."""

    registry_name = "linear"

    def __init__(self, obs_dim: int, bottleneck: int = 2, normalize: bool = True) -> None:
        super().__init__(obs_dim, normalize=normalize)
        self.bottleneck = int(bottleneck)
        self.encoder = nn.Linear(obs_dim, self.bottleneck)
        self.decoder = nn.Linear(self.bottleneck, obs_dim)

    def hparams(self) -> dict:
        return {"obs_dim": self.obs_dim, "bottleneck": self.bottleneck, "normalize": self.normalizer.enabled}

    def reset_parameters(self, generator=None) -> None:
        for layer in (self.encoder, self.decoder):
            nn.init.normal_(layer.weight, std=0.3, generator=generator)
            nn.init.zeros_(layer.bias)

    def reconstruct(self, x):
        return self.decoder(self.encoder(x))
