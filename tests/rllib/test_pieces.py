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


def test_a_damaged_cache_file_is_refitted_and_replaced(tmp_path, caplog):
    demos = Demonstrations.from_episodes([np.random.default_rng(0).normal(size=(60, 4)).astype(np.float32)])
    make = lambda d: MixtureOfAutoencoders(d, num_experts=2, bottleneck=2)  # noqa: E731
    settings = {"epochs": 20, "lr": 1e-3, "seed": 0}
    good = cached_fit(str(tmp_path), demos, make, settings)
    (path,) = tmp_path.glob("*.pt")
    intact = path.read_bytes()
    path.write_bytes(intact[: len(intact) // 2])  # truncated, e.g. a full disk or a killed copy
    with caplog.at_level("WARNING", logger="rllib_moeguide.rllib.pieces"):
        refitted = cached_fit(str(tmp_path), demos, make, settings)
    assert "is damaged" in caplog.text and str(path) in caplog.text and "refitting and replacing it" in caplog.text
    np.testing.assert_array_equal(refitted.loss(demos.states), good.loss(demos.states))  # same seed: the same fit
    assert path.read_bytes() != intact[: len(intact) // 2]  # replaced ...
    caplog.clear()
    with caplog.at_level("WARNING", logger="rllib_moeguide.rllib.pieces"):
        again = cached_fit(str(tmp_path), demos, make, settings)  # ... by a readable file
    assert "damaged" not in caplog.text
    np.testing.assert_array_equal(again.loss(demos.states), good.loss(demos.states))
