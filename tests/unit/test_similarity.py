"""Similarity models: separation, mixtures, missing features, persistence, errors."""

import importlib.util
import sys

import numpy as np
import pytest
import torch

from rllib_moeguide.calibration import roc_auc
from rllib_moeguide.similarity import Autoencoder, MixtureOfAutoencoders, SimilarityModel, VariationalAutoencoder

from .datasets import curve_in_8d, off_curve_8d, three_lines_in_8d

MODELS = {
    "moe": lambda: MixtureOfAutoencoders(8, num_experts=2, bottleneck=2),
    "ae": lambda: Autoencoder(8, bottleneck=2),
    "vae": lambda: VariationalAutoencoder(8, bottleneck=2),
}


@pytest.fixture(scope="module")
def curve():
    return {"train": curve_in_8d(400), "test": curve_in_8d(400, seed=5), "off": off_curve_8d(400)}


@pytest.fixture(scope="module")
def fitted(curve):
    return {name: make().fit(curve["train"], epochs=1500, seed=0) for name, make in MODELS.items()}


class TestSeparation:
    @pytest.mark.parametrize("name", ["moe", "ae"])
    def test_autoencoders_separate_a_curve_from_off_curve_points(self, fitted, curve, name):
        model = fitted[name]
        on, off = model.loss(curve["test"]), model.loss(curve["off"])
        assert on.shape == (400,) and on.dtype == np.float32
        # A clear margin: the typical off-curve point is 10x worse than nearly all on-curve points.
        assert np.median(off) > 10 * np.quantile(on, 0.95)
        assert roc_auc(on, off) > 0.99

    def test_vae_scores_are_deterministic_and_separate(self, fitted, curve):
        vae = fitted["vae"]
        np.testing.assert_array_equal(vae.loss(curve["test"]), vae.loss(curve["test"]))
        assert roc_auc(vae.loss(curve["test"]), vae.loss(curve["off"])) > 0.95

    # The VAE's objective keeps a KL term, so it cannot fall as far.
    @pytest.mark.parametrize("name, factor", [("moe", 0.05), ("ae", 0.05), ("vae", 0.5)])
    def test_training_loss_decreases(self, fitted, name, factor):
        history = fitted[name].history
        assert history.shape == (1500,)
        assert history[-1] < factor * history[0]

    def test_more_experts_fit_a_multimodal_set_better(self):
        states, held_out = three_lines_in_8d(600), three_lines_in_8d(300, seed=3)
        one = MixtureOfAutoencoders(8, num_experts=1, bottleneck=1).fit(states, epochs=800)
        three = MixtureOfAutoencoders(8, num_experts=3, bottleneck=1).fit(states, epochs=800)
        assert three.history[-1] < 0.25 * one.history[-1]
        assert np.median(three.loss(held_out)) < 0.5 * np.median(one.loss(held_out))

    def test_gate_weights_are_a_distribution(self, fitted, curve):
        weights = fitted["moe"].expert_weights(curve["test"])
        assert weights.shape == (400, 2)
        np.testing.assert_allclose(weights.sum(axis=1), 1.0, rtol=1e-5)
        assert (weights >= 0).all()

    def test_single_expert_has_no_gate(self):
        model = MixtureOfAutoencoders(8, num_experts=1, bottleneck=2)
        assert model.gate is None
        assert sum(p.numel() for p in model.parameters()) == sum(
            p.numel() for p in Autoencoder(8, bottleneck=2).parameters()
        )


class TestFitting:
    def test_same_seed_same_model_other_seed_other_model(self, curve):
        a = Autoencoder(8, bottleneck=2).fit(curve["train"], epochs=50, seed=3)
        b = Autoencoder(8, bottleneck=2).fit(curve["train"], epochs=50, seed=3)
        c = Autoencoder(8, bottleneck=2).fit(curve["train"], epochs=50, seed=4)
        np.testing.assert_array_equal(a.loss(curve["test"]), b.loss(curve["test"]))
        assert not np.array_equal(a.loss(curve["test"]), c.loss(curve["test"]))

    def test_refit_starts_afresh(self, curve):
        model = Autoencoder(8, bottleneck=2)
        first = model.fit(curve["train"], epochs=50, seed=1).loss(curve["test"])
        model.fit(curve["train"], epochs=50, seed=1)
        np.testing.assert_array_equal(model.loss(curve["test"]), first)

    def test_normalisation_makes_the_loss_scale_invariant(self, curve):
        scale = np.array([1000, 1, 1, 1, 0.001, 1, 1, 1], np.float32)
        raw = Autoencoder(8, bottleneck=2).fit(curve["train"], epochs=200)
        scaled = Autoencoder(8, bottleneck=2).fit(curve["train"] * scale + 5, epochs=200)
        np.testing.assert_allclose(
            scaled.loss(curve["test"] * scale + 5), raw.loss(curve["test"]), rtol=0.05, atol=1e-5
        )

    def test_normalisation_is_fitted_and_switchable(self, curve):
        on = Autoencoder(8, bottleneck=2).fit(curve["train"], epochs=5)
        np.testing.assert_allclose(on.normalizer.mean.numpy(), curve["train"].mean(0), rtol=1e-4, atol=1e-5)
        off = Autoencoder(8, bottleneck=2, normalize=False).fit(curve["train"], epochs=5)
        assert not off.normalizer.enabled
        assert off.normalizer.mean.abs().max() == 0 and (off.normalizer.std == 1).all()

    def test_constant_feature_is_centred_not_blown_up(self):
        states = curve_in_8d(200)
        states[:, 2] = 4.0
        model = Autoencoder(8, bottleneck=2).fit(states, epochs=20)
        assert model.normalizer.std[2] == 1.0 and model.normalizer.mean[2] == 4.0
        assert np.isfinite(model.loss(states)).all()

    def test_fit_info_records_the_run(self, curve):
        model = MixtureOfAutoencoders(8, num_experts=2, bottleneck=2).fit(curve["train"], epochs=7, lr=3e-3, seed=9)
        info = model.fit_info
        assert (info["epochs"], info["lr"], info["seed"], info["num_states"]) == (7, 3e-3, 9, 400)
        assert info["missing_fraction"] == 0.0

    def test_log_every_prints_progress(self, curve, capsys):
        Autoencoder(8, bottleneck=2).fit(curve["train"], epochs=4, log_every=2)
        out = capsys.readouterr().out
        assert "epoch 2/4" in out and "epoch 4/4" in out


class TestMissingFeatures:
    @pytest.fixture(scope="class")
    @staticmethod
    def holed():
        states = curve_in_8d(400)
        rng = np.random.default_rng(0)
        states[rng.random(400) < 0.3, 0] = np.nan
        states[rng.random(400) < 0.3, 3] = np.nan
        return states

    def test_training_with_holes_still_separates_full_observations(self, holed, curve):
        model = MixtureOfAutoencoders(8, num_experts=2, bottleneck=2).fit(holed, epochs=600)
        assert np.isfinite(model.history).all()
        assert 0.05 < model.fit_info["missing_fraction"] < 0.1
        on, off = model.loss(curve["test"]), model.loss(curve["off"])
        assert np.isfinite(on).all()
        assert roc_auc(on, off) > 0.99

    def test_normaliser_ignores_missing_entries(self, holed):
        model = Autoencoder(8, bottleneck=2).fit(holed, epochs=2)
        np.testing.assert_allclose(model.normalizer.mean.numpy(), np.nanmean(holed, axis=0), rtol=1e-4, atol=1e-5)

    def test_training_objective_leaves_missing_entries_out(self, holed):
        model = Autoencoder(8, bottleneck=2).fit(holed, epochs=2)
        x = torch.from_numpy(np.nan_to_num(holed))
        mask = torch.from_numpy(~np.isnan(holed)).float()
        with torch.no_grad():
            expected = (((model.reconstruct(x) - x) ** 2) * mask).sum() / mask.sum()
            got = model.training_loss(x, mask, torch.Generator())
            unmasked = model.training_loss(x, None, torch.Generator())
        assert got.item() == pytest.approx(expected.item(), rel=1e-6)
        assert unmasked.item() != pytest.approx(expected.item(), rel=1e-3)

    def test_scoring_a_holed_state_averages_over_observed_features(self, holed, curve):
        model = Autoencoder(8, bottleneck=2).fit(holed, epochs=50)
        state = curve["test"][:1].copy()
        state[0, 5] = np.nan
        # Reference: impute at the mean (0 after standardisation) and average the 7 observed errors.
        xn = (
            np.nan_to_num(state, nan=model.normalizer.mean[5].item()) - model.normalizer.mean.numpy()
        ) / model.normalizer.std.numpy()
        with torch.no_grad():
            err = (model.reconstruct(torch.from_numpy(xn.astype(np.float32))).numpy() - xn) ** 2
        expected = np.delete(err[0], 5).mean()
        assert model.loss(state)[0] == pytest.approx(expected, rel=1e-5)

    def test_feature_errors_are_what_the_loss_averages(self, holed, curve):
        model = Autoencoder(8, bottleneck=2).fit(holed, epochs=50)
        states = curve["test"][:4].copy()
        full = model.feature_errors(states)
        assert full.shape == (4, 8) and np.all(full >= 0)
        np.testing.assert_allclose(full.mean(axis=1), model.loss(states), rtol=1e-5)
        states[1, 5] = np.nan
        holed_errors = model.feature_errors(states)
        assert np.isnan(holed_errors[1, 5]) and np.isfinite(np.delete(holed_errors, [13])).all()
        np.testing.assert_allclose(np.nanmean(holed_errors, axis=1), model.loss(states), rtol=1e-5)

    def test_feature_nan_in_every_state_is_an_error(self, holed):
        states = holed.copy()
        states[:, 6] = np.nan
        with pytest.raises(ValueError, match=r"feature\(s\) \[6\] are NaN in every state"):
            Autoencoder(8).fit(states, epochs=1)

    def test_declared_unobserved_features_never_enter_a_loss(self, curve, tmp_path):
        """Demonstrations without features 5 and 6: no state's loss depends on them, the agent's full states
        included."""
        states = curve["train"].copy()
        states[:, [5, 6]] = np.nan
        model = Autoencoder(8, bottleneck=2).fit(states, epochs=200, unobserved_features=[5, 6])
        assert model.unobserved_features == (5, 6) and model.fit_info["unobserved_features"] == [5, 6]
        agent = curve["off"][:50].copy()
        before = model.loss(agent)
        agent[:, 5] += 100.0
        agent[:, 6] = np.nan
        np.testing.assert_array_equal(model.loss(agent), before)
        assert np.isnan(model.feature_errors(agent)[:, [5, 6]]).all()
        # What the model learnt is the other features: a change there still counts.
        on_curve = curve["test"][:50].copy()
        near = model.loss(on_curve)
        on_curve[:, 0] += 10.0
        assert (model.loss(on_curve) > near).all()
        # Saved and loaded, it still leaves them out.
        model.save(tmp_path / "m.pt")
        np.testing.assert_array_equal(SimilarityModel.load(tmp_path / "m.pt").loss(agent), model.loss(agent))
        # Declared but observed in the data: blanked, so the same model as with NaN there.
        blanked = Autoencoder(8, bottleneck=2).fit(curve["train"], epochs=200, unobserved_features=[5, 6])
        np.testing.assert_array_equal(blanked.loss(agent), model.loss(agent))

    @pytest.mark.parametrize(
        "features, message",
        [
            ([8], r"must name distinct features in 0..7"),
            ([1, 1], "must name distinct features"),
            ("vx", "must be a list of feature indices"),
            (list(range(8)), "leaves none of the 8 features observed"),
        ],
    )
    def test_bad_unobserved_features(self, curve, features, message):
        with pytest.raises(ValueError, match=message):
            Autoencoder(8).fit(curve["train"], epochs=1, unobserved_features=features)

    def test_rows_without_any_observation_are_dropped_with_a_warning(self):
        states = curve_in_8d(50)
        states[:3] = np.nan
        with pytest.warns(UserWarning, match="dropping 3 of 50"):
            model = Autoencoder(8).fit(states, epochs=1)
        assert model.fit_info["num_states"] == 47


class TestPersistence:
    @pytest.mark.parametrize("name", list(MODELS))
    def test_save_load_round_trip_is_bit_identical(self, fitted, curve, tmp_path, name):
        path = tmp_path / f"{name}.pt"
        fitted[name].save(path)
        loaded = SimilarityModel.load(path)
        assert type(loaded) is type(fitted[name])
        assert loaded.hparams() == fitted[name].hparams()
        np.testing.assert_array_equal(loaded.loss(curve["off"]), fitted[name].loss(curve["off"]))
        np.testing.assert_array_equal(loaded.history, fitted[name].history)
        assert loaded.fit_info == fitted[name].fit_info

    def test_normaliser_travels_with_the_model(self, tmp_path, curve):
        model = Autoencoder(8, bottleneck=2, normalize=False).fit(curve["train"] + 3, epochs=5)
        model.save(tmp_path / "m.pt")
        loaded = Autoencoder.load(tmp_path / "m.pt")
        assert not loaded.normalizer.enabled

    def test_subclass_load_checks_the_class(self, fitted, tmp_path):
        fitted["vae"].save(tmp_path / "vae.pt")
        with pytest.raises(ValueError, match="holds a VariationalAutoencoder, not a MixtureOfAutoencoders"):
            MixtureOfAutoencoders.load(tmp_path / "vae.pt")

    def test_missing_corrupt_and_foreign_files(self, tmp_path, fitted):
        with pytest.raises(FileNotFoundError, match="does not exist"):
            SimilarityModel.load(tmp_path / "nope.pt")
        fitted["ae"].save(tmp_path / "ok.pt")
        data = (tmp_path / "ok.pt").read_bytes()
        (tmp_path / "cut.pt").write_bytes(data[: len(data) // 2])
        with pytest.raises(ValueError, match="not a readable similarity model file"):
            SimilarityModel.load(tmp_path / "cut.pt")
        torch.save({"weights": torch.zeros(3)}, tmp_path / "other.pt")
        with pytest.raises(ValueError, match="not a similarity model file"):
            SimilarityModel.load(tmp_path / "other.pt")

    def test_unfitted_model_cannot_be_saved_or_scored(self, tmp_path):
        model = Autoencoder(8)
        with pytest.raises(RuntimeError, match="before fit"):
            model.save(tmp_path / "m.pt")
        with pytest.raises(RuntimeError, match="before fit"):
            model.loss(np.zeros((1, 8)))


class TestBadInput:
    def test_wrong_width(self, fitted):
        with pytest.raises(ValueError, match="states have 7 features, the model was built for obs_dim=8"):
            fitted["moe"].loss(np.zeros((3, 7)))

    def test_one_dimensional_state_gets_a_hint(self, fitted):
        with pytest.raises(ValueError, match=r"use states\[None\]"):
            fitted["moe"].loss(np.zeros(8))

    def test_inf_is_rejected_in_fit_and_loss(self, fitted):
        states = curve_in_8d(20)
        states[4, 1] = np.inf
        with pytest.raises(ValueError, match="inf .*state 4, feature 1"):
            Autoencoder(8).fit(states, epochs=1)
        with pytest.raises(ValueError, match="inf"):
            fitted["ae"].loss(states)

    def test_huge_states_are_standardised_in_float64(self):
        # States ~1e20 (finite in float32) square to ~1e40: a float32 std would be inf and every
        # state, zeros included, would reconstruct "perfectly" (R_sim = 1 everywhere).
        states, off = curve_in_8d(200), off_curve_8d(50)
        model = Autoencoder(8, bottleneck=1).fit(states * 1e20, epochs=300, seed=0)
        assert torch.isfinite(model.normalizer.std).all() and (model.normalizer.std > 1e18).all()
        # Standardised, the scale is gone: the same losses as a model of the unscaled states.
        unscaled = Autoencoder(8, bottleneck=1).fit(states, epochs=300, seed=0)
        np.testing.assert_allclose(model.loss(off * 1e20), unscaled.loss(off), rtol=1e-3)
        assert np.median(model.loss(off * 1e20)) > 3 * np.median(model.loss(states * 1e20))

    def test_states_beyond_float32_are_named_as_overflow(self):
        states = curve_in_8d(20).astype(np.float64)
        states[3, 2] = 1e39
        with pytest.raises(ValueError, match=r"state 3, feature 2 is 1e\+39, which overflows float32"):
            Autoencoder(8).fit(states, epochs=1)

    def test_non_numeric_states(self):
        with pytest.raises(ValueError, match="states must be numeric"):
            Autoencoder(2).fit([["a", "b"], ["c", "d"]], epochs=1)

    def test_too_few_states(self):
        with pytest.raises(ValueError, match="at least 2 states"):
            Autoencoder(8).fit(curve_in_8d(1), epochs=1)

    def test_state_without_observations_cannot_be_scored(self, fitted):
        with pytest.raises(ValueError, match="no observed feature"):
            fitted["ae"].loss(np.full((2, 8), np.nan))

    @pytest.mark.parametrize(
        "make, message",
        [
            (lambda: MixtureOfAutoencoders(0), r"obs_dim must be an integer >= 1, got 0"),
            (lambda: MixtureOfAutoencoders(8, num_experts=0), r"num_experts must be an integer >= 1, got 0"),
            (lambda: MixtureOfAutoencoders(8, num_experts=2.5), r"num_experts must be an integer >= 1, got 2.5"),
            (lambda: MixtureOfAutoencoders(8, bottleneck=0), r"bottleneck must be an integer >= 1, got 0"),
            (lambda: MixtureOfAutoencoders(8, hidden=(64, 0)), r"hidden entries must be an integer >= 1, got 0"),
            (
                lambda: MixtureOfAutoencoders(8, activation="gelu"),
                r"activation must be one of \['elu', 'relu', 'tanh'\], got 'gelu'",
            ),
            (lambda: MixtureOfAutoencoders(8, normalize="yes"), r"normalize must be True or False"),
            (lambda: VariationalAutoencoder(8, kl_weight=-1), r"kl_weight must be a finite number >= 0, got -1"),
        ],
    )
    def test_bad_hyperparameters(self, make, message):
        with pytest.raises(ValueError, match=message):
            make()

    @pytest.mark.parametrize(
        "kwargs, message",
        [
            (dict(epochs=0), r"epochs must be an integer >= 1, got 0"),
            (dict(lr=0.0), r"lr must be a finite number > 0, got 0.0"),
            (dict(lr=float("nan")), r"lr must be a finite number > 0"),
            (dict(seed="a"), r"seed must be an integer, got 'a'"),
            (dict(log_every=0), r"log_every must be an integer >= 1, got 0"),
        ],
    )
    def test_bad_fit_arguments(self, kwargs, message):
        with pytest.raises(ValueError, match=message):
            Autoencoder(8).fit(curve_in_8d(10), **kwargs)


class TestRegistry:
    """Similarity models by name: the built-ins, and a model of one's own in one file."""

    @staticmethod
    def _user_model():
        import importlib.util
        import os
        import sys

        path = os.path.join(os.path.dirname(os.path.dirname(__file__)), "data", "extension", "linear_model.py")
        spec = importlib.util.spec_from_file_location("linear_model_under_test", path)
        module = importlib.util.module_from_spec(spec)
        sys.modules[spec.name] = module
        spec.loader.exec_module(module)
        return module.LinearAutoencoder

    def test_built_in_names_and_what_each_constructor_takes(self):
        assert {"moe", "ae", "vae"} <= set(SimilarityModel.names())
        settings = dict(num_experts=3, bottleneck=2, hidden=(16,), normalize=False)
        moe = SimilarityModel.named("moe").from_settings(8, **settings)
        assert (
            isinstance(moe, MixtureOfAutoencoders) and moe.hparams()["num_experts"] == 3 and not moe.normalizer.enabled
        )
        ae = SimilarityModel.named("ae").from_settings(8, **settings)  # no experts: num_experts is not passed
        assert type(ae) is Autoencoder and ae.hparams()["bottleneck"] == 2 and ae.hparams()["hidden"] == [16]
        assert type(SimilarityModel.named("vae").from_settings(8, **settings)) is VariationalAutoencoder
        with pytest.raises(
            ValueError, match=r"no similarity model is registered as 'pca'; registered: \['moe', 'ae', 'vae'"
        ):
            SimilarityModel.named("pca")

    def test_a_model_of_ones_own_registers_by_its_name_fits_saves_and_loads(self, curve, tmp_path, similarity_registry):
        LinearAutoencoder = self._user_model()
        assert SimilarityModel.named("linear") is LinearAutoencoder and "linear" in SimilarityModel.names()
        model = SimilarityModel.named("linear").from_settings(
            8, num_experts=4, bottleneck=2, hidden=(32,), normalize=True
        )
        model.fit(curve["train"], epochs=300, seed=0)
        assert model.hparams() == {"obs_dim": 8, "bottleneck": 2, "normalize": True}
        model.save(tmp_path / "linear.pt")
        loaded = SimilarityModel.load(tmp_path / "linear.pt")
        assert type(loaded) is LinearAutoencoder
        np.testing.assert_array_equal(loaded.loss(curve["off"]), model.loss(curve["off"]))
        assert np.median(model.loss(curve["off"])) > np.median(model.loss(curve["test"]))  # it learnt something
        self._user_model()  # the same file imported again: the same class, no clash
        copy = tmp_path / "copy_of_linear_model.py"
        copy.write_text(open(sys.modules[LinearAutoencoder.__module__].__file__).read())
        spec = importlib.util.spec_from_file_location("another_linear_model", copy)
        with pytest.raises(
            TypeError, match=r"similarity model name 'linear' is taken by linear_model_under_test.LinearAutoencoder"
        ):
            spec.loader.exec_module(importlib.util.module_from_spec(spec))  # another file claiming the name

    def test_a_name_taken_by_another_class_is_refused(self, similarity_registry):
        with pytest.raises(
            TypeError, match=r"similarity model name 'ae' is taken by rllib_moeguide.similarity.autoencoder.Autoencoder"
        ):
            type("Impostor", (Autoencoder,), {"registry_name": "ae", "__module__": "somewhere.else"})
        with pytest.raises(TypeError, match="registry_name must be a non-empty string"):
            type("Nameless", (Autoencoder,), {"registry_name": "", "__module__": "somewhere.else"})
