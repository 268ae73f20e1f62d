"""Building the reward pieces: fitted similarity models are cached by content hash and shared."""

import numpy as np

import rllib_moeguide.rllib.pieces as pieces
from rllib_moeguide.demos import Demonstrations
from rllib_moeguide.rllib.pieces import cached_fit
from rllib_moeguide.similarity import MixtureOfAutoencoders


def test_second_request_loads_instead_of_fitting(tmp_path, monkeypatch):
    fits = []
    real_fit = pieces.fit_similarity_model
    monkeypatch.setattr(pieces, "fit_similarity_model", lambda model, demos, **kw: (fits.append(1), real_fit(model, demos, **kw))[1])
    demos = Demonstrations.from_episodes([np.random.default_rng(0).normal(size=(60, 4)).astype(np.float32)])
    make = lambda d: MixtureOfAutoencoders(d, num_experts=2, bottleneck=2)  # noqa: E731
    first = cached_fit(str(tmp_path), demos, make, {"epochs": 20, "lr": 1e-3, "seed": 0})
    second = cached_fit(str(tmp_path), demos, make, {"epochs": 20, "lr": 1e-3, "seed": 0})
    assert fits == [1]
    np.testing.assert_array_equal(first.loss(demos.states), second.loss(demos.states))
    # Any change of data or settings is another model.
    cached_fit(str(tmp_path), demos, make, {"epochs": 21, "lr": 1e-3, "seed": 0})
    other = Demonstrations.from_episodes([demos.states[:50]])
    cached_fit(str(tmp_path), other, make, {"epochs": 20, "lr": 1e-3, "seed": 0})
    assert fits == [1, 1, 1]
    assert len(list(tmp_path.glob("*.pt"))) == 3
