"""Similarity models: fitted on demonstration states, they score any state by a loss.

Pure torch; nothing here imports Ray.

>>> from rllib_moeguide.similarity import MixtureOfAutoencoders, SimilarityModel
"""

from rllib_moeguide.similarity.autoencoder import Autoencoder
from rllib_moeguide.similarity.base import FILE_FORMAT, SimilarityModel
from rllib_moeguide.similarity.mixture import MixtureOfAutoencoders
from rllib_moeguide.similarity.normalizer import Normalizer
from rllib_moeguide.similarity.vae import VariationalAutoencoder

__all__ = [
    "SimilarityModel",
    "MixtureOfAutoencoders",
    "Autoencoder",
    "VariationalAutoencoder",
    "Normalizer",
    "FILE_FORMAT",
]
