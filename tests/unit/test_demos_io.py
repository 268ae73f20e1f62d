"""load_demos / Demonstrations: formats, thinning, and every bad-input case."""

import numpy as np
import pandas as pd
import pytest

from rllib_moeguide.demos import DemoFormatError, Demonstrations, gap_from_paper_name, load_demos

FORMATS = [".npz", ".csv", ".parquet"]


@pytest.fixture
def demos():
    rng = np.random.default_rng(0)
    episodes = [rng.normal(size=(n, 5)).astype(np.float32) for n in (23, 7, 12)]
    episodes[1][2, 3] = np.nan  # a missing feature
    return Demonstrations.from_episodes(episodes)


class TestRoundTrip:
    @pytest.mark.parametrize("ext", FORMATS)
    def test_save_load_round_trip(self, demos, tmp_path, ext):
        path = tmp_path / f"demo{ext}"
        demos.save(path)
        loaded = load_demos(path)
        assert loaded.source == str(path)
        np.testing.assert_array_equal(loaded.episode_lengths, [23, 7, 12])
        np.testing.assert_array_equal(loaded.states, demos.states)  # NaN == NaN position-wise here
        assert loaded.states.dtype == np.float32

    def test_views(self, demos):
        assert (len(demos), demos.obs_dim, demos.num_episodes) == (42, 5, 3)
        np.testing.assert_array_equal(demos.episode_starts, [0, 23, 30])
        np.testing.assert_array_equal(demos.episode(-1), demos.states[30:])
        assert demos.missing_fraction[3] == pytest.approx(1 / 42)
        assert "42 states x 5 features in 3 episode(s)" in demos.summary()

    def test_npz_episodes_in_natural_order(self, tmp_path):
        arrays = {f"episode_{i}": np.full((2, 1), i, np.float32) for i in (10, 2, 0, 1)}
        np.savez(tmp_path / "d.npz", **arrays)
        loaded = load_demos(tmp_path / "d.npz")
        assert loaded.states[::2, 0].tolist() == [0, 1, 2, 10]

    def test_positional_npz(self, tmp_path):
        np.savez(tmp_path / "d.npz", np.zeros((3, 2)), np.ones((4, 2)))
        assert load_demos(tmp_path / "d.npz").episode_lengths.tolist() == [3, 4]

    def test_table_rows_are_sorted_and_step_holes_allowed(self, tmp_path):
        frame = pd.DataFrame({"episode": [1, 0, 0, 1], "step": [5, 10, 0, 0], "obs_0": [4.0, 2.0, 1.0, 3.0]})
        frame.to_csv(tmp_path / "d.csv", index=False)
        loaded = load_demos(tmp_path / "d.csv")
        assert loaded.states[:, 0].tolist() == [1.0, 2.0, 3.0, 4.0]
        assert loaded.episode_lengths.tolist() == [2, 2]

    def test_empty_csv_field_is_a_missing_feature(self, tmp_path):
        (tmp_path / "d.csv").write_text("episode,step,obs_0,obs_1\n0,0,1.5,\n0,1,2.5,3.0\n")
        states = load_demos(tmp_path / "d.csv").states
        assert np.isnan(states[0, 1]) and states[1, 1] == 3.0


class TestThinning:
    def test_gap_keeps_every_gth_state_per_episode(self, demos):
        thinned = load_demos(demos, gap=5)
        assert thinned.episode_lengths.tolist() == [5, 2, 3]  # ceil(23/5), ceil(7/5), ceil(12/5)
        np.testing.assert_array_equal(thinned.episode(0), demos.episode(0)[::5])
        np.testing.assert_array_equal(thinned.episode(2), demos.episode(2)[[0, 5, 10]])

    def test_num_demos_keeps_the_first_episodes(self, demos):
        thinned = load_demos(demos, num_demos=2)
        assert thinned.episode_lengths.tolist() == [23, 7]

    def test_drop_features(self, demos):
        thinned = load_demos(demos, drop_features=[0, -1])
        np.testing.assert_array_equal(thinned.states, demos.states[:, 1:4])

    def test_paper_setting_names(self):
        assert gap_from_paper_name("l10_g4") == (10, 5)
        assert gap_from_paper_name("l10_s5") == (10, 5)
        assert gap_from_paper_name("l1_g19") == gap_from_paper_name("l1_s20") == (1, 20)
        with pytest.raises(ValueError, match="must look like 'l10_g4'"):
            gap_from_paper_name("ten_demos")

    @pytest.mark.parametrize(
        "kwargs, message",
        [
            (dict(gap=0), r"gap must be an integer >= 1 \(1 keeps every state\), got 0"),
            (dict(gap=2.5), r"gap must be an integer >= 1"),
            (dict(num_demos=0), r"num_demos must be an integer >= 1 or None, got 0"),
            (dict(num_demos=4), r"num_demos=4 but <array> holds only 3 episode\(s\)"),
            (dict(drop_features=[5]), r"drop_features: index 5 out of range for 5 features"),
            (dict(drop_features=[1, -4]), r"names a feature twice"),
            (dict(drop_features=[0, 1, 2, 3, 4]), r"would drop all 5 features"),
            (dict(drop_features="x"), r"drop_features must be a list of feature indices"),
        ],
    )
    def test_bad_thinning_arguments(self, demos, kwargs, message):
        with pytest.raises(ValueError, match=message):
            load_demos(demos, **kwargs)


class TestHide:
    """Demonstrations recorded without some sensors (the paper's missing features)."""

    def test_unobserved_features_are_nan_everywhere_and_recorded(self, demos):
        hidden = demos.hide([1, 3])
        assert np.isnan(hidden.states[:, [1, 3]]).all() and hidden.unobserved == (1, 3)
        np.testing.assert_array_equal(hidden.states[:, [0, 2, 4]], demos.states[:, [0, 2, 4]])
        assert demos.unobserved == () and not np.isnan(demos.states[:, 1]).all()  # the original is unchanged
        assert "2 feature(s) unobserved [1, 3]" in hidden.summary()

    def test_fraction_blanks_that_share_of_each_feature_reproducibly(self):
        full = Demonstrations.from_episodes([np.arange(400, dtype=np.float32).reshape(100, 4)] * 2)
        hidden = full.hide(fraction=0.3, seed=4)
        np.testing.assert_array_equal(
            np.isnan(hidden.states).sum(axis=0), [60, 60, 60, 60]
        )  # round(0.3 x 200) per feature
        np.testing.assert_array_equal(np.isnan(full.hide(fraction=0.3, seed=4).states), np.isnan(hidden.states))
        assert not np.array_equal(np.isnan(full.hide(fraction=0.3, seed=5).states), np.isnan(hidden.states))
        both = full.hide([0], fraction=0.3, seed=4)
        assert np.isnan(both.states[:, 0]).all() and np.isnan(both.states[:, 1:]).sum(axis=0).tolist() == [60, 60, 60]
        assert full.hide() is full

    def test_thinning_keeps_the_declaration_and_load_demos_accepts_it(self, demos):
        hidden = demos.hide([3])
        thinned = load_demos(hidden, gap=5, drop_features=[0])  # renumbered: feature 3 is now 2
        assert thinned.unobserved == (2,) and np.isnan(thinned.states[:, 2]).all()
        assert load_demos(hidden, drop_features=[3]).unobserved == ()  # dropped: nothing left to declare
        undeclared = Demonstrations(hidden.states, hidden.episode_lengths)  # the same NaN column, not declared
        with pytest.raises(DemoFormatError, match=r"feature\(s\) \[3\] are NaN \(unobserved\) in every state"):
            load_demos(undeclared)

    @pytest.mark.parametrize(
        "kwargs, message",
        [
            (dict(features=[5]), r"unobserved_features: index 5 out of range for 5 features"),
            (dict(features=[1, 1]), r"unobserved_features=\[1, 1\] names a feature twice"),
            (dict(features="vx"), r"unobserved_features must be a list of feature indices, got 'vx'"),
            (dict(features=[0, 1, 2, 3, 4]), r"would leave none of the 5 features of <array> observed"),
            (dict(fraction=1.0), r"unobserved_fraction must be a number in \[0, 1\)"),
            (dict(fraction=-0.1), r"unobserved_fraction must be a number in \[0, 1\)"),
            (dict(fraction="some"), r"unobserved_fraction must be a number in \[0, 1\)"),
        ],
    )
    def test_bad_arguments(self, demos, kwargs, message):
        with pytest.raises(ValueError, match=message):
            demos.hide(**kwargs)


class TestBadFiles:
    def test_missing_file(self, tmp_path):
        with pytest.raises(FileNotFoundError, match="nope.npz' does not exist"):
            load_demos(tmp_path / "nope.npz")

    def test_unknown_extension(self, tmp_path):
        (tmp_path / "d.json").write_text("[]")
        with pytest.raises(
            DemoFormatError,
            match=r"d.json: unknown demonstration file extension '.json'; allowed: \['.npz', '.csv', '.parquet'\]",
        ):
            load_demos(tmp_path / "d.json")

    @pytest.mark.parametrize("ext", FORMATS)
    def test_empty_file(self, tmp_path, ext):
        (tmp_path / f"d{ext}").write_bytes(b"")
        with pytest.raises(DemoFormatError, match="file is empty"):
            load_demos(tmp_path / f"d{ext}")

    @pytest.mark.parametrize("ext", [".npz", ".parquet"])
    def test_truncated_binary_file(self, demos, tmp_path, ext):
        demos.save(tmp_path / f"full{ext}")
        data = (tmp_path / f"full{ext}").read_bytes()
        (tmp_path / f"cut{ext}").write_bytes(data[: len(data) // 2])
        with pytest.raises(DemoFormatError, match="corrupt or truncated"):
            load_demos(tmp_path / f"cut{ext}")

    def test_truncated_csv_is_not_taken_for_missing_features(self, tmp_path):
        (tmp_path / "d.csv").write_text("episode,step,obs_0,obs_1,obs_2\n0,0,1,2,3\n0,1,1,2")
        with pytest.raises(DemoFormatError, match="line 3 has 4 field.* header has 5 .*truncated"):
            load_demos(tmp_path / "d.csv")

    def test_header_only_csv(self, tmp_path):
        (tmp_path / "d.csv").write_text("episode,step,obs_0\n")
        with pytest.raises(DemoFormatError, match="no rows"):
            load_demos(tmp_path / "d.csv")

    def test_non_numeric_column(self, tmp_path):
        (tmp_path / "d.csv").write_text("episode,step,obs_0,obs_1\n0,0,1.0,2.0\n0,1,1.0,fast\n")
        with pytest.raises(DemoFormatError, match=r"column 'obs_1' is not numeric \(e.g. 'fast' in row 1\)"):
            load_demos(tmp_path / "d.csv")

    def test_missing_and_unexpected_columns(self, tmp_path):
        pd.DataFrame({"step": [0], "obs_0": [1.0]}).to_parquet(tmp_path / "a.parquet")
        with pytest.raises(DemoFormatError, match="missing column 'episode'"):
            load_demos(tmp_path / "a.parquet")
        pd.DataFrame({"episode": [0], "step": [0], "obs_0": [1.0], "obs_2": [1.0]}).to_csv(
            tmp_path / "b.csv", index=False
        )
        with pytest.raises(DemoFormatError, match=r"unexpected column\(s\) \['obs_2'\]"):
            load_demos(tmp_path / "b.csv")

    def test_duplicate_steps(self, tmp_path):
        pd.DataFrame({"episode": [0, 0], "step": [3, 3], "obs_0": [1.0, 2.0]}).to_csv(tmp_path / "d.csv", index=False)
        with pytest.raises(DemoFormatError, match=r"duplicate \(episode, step\) = \(0, 3\)"):
            load_demos(tmp_path / "d.csv")

    def test_inconsistent_widths_across_episodes(self, tmp_path):
        np.savez(tmp_path / "d.npz", episode_0=np.zeros((3, 4)), episode_1=np.zeros((3, 5)))
        with pytest.raises(
            DemoFormatError, match="inconsistent widths.*'episode_0' has 4 features, array 'episode_1' has 5"
        ):
            load_demos(tmp_path / "d.npz")

    def test_wrong_rank_and_dtype_in_npz(self, tmp_path):
        np.savez(tmp_path / "a.npz", episode_0=np.zeros(4))
        with pytest.raises(DemoFormatError, match=r"shape \(4,\); each episode must be 2-D"):
            load_demos(tmp_path / "a.npz")
        np.savez(tmp_path / "b.npz", episode_0=np.array([["a", "b"]]))
        with pytest.raises(DemoFormatError, match="non-numeric dtype"):
            load_demos(tmp_path / "b.npz")
        np.savez(tmp_path / "c.npz")
        with pytest.raises(DemoFormatError, match="holds no arrays"):
            load_demos(tmp_path / "c.npz")

    @pytest.mark.parametrize("ext", FORMATS)
    def test_inf_values(self, demos, tmp_path, ext):
        states = demos.states.copy()
        states[30, 2] = -np.inf
        bad = Demonstrations(states, demos.episode_lengths)
        bad.save(tmp_path / f"d{ext}")
        with pytest.raises(DemoFormatError, match="inf value at state 30, feature 2"):
            load_demos(tmp_path / f"d{ext}")

    def test_values_beyond_float32_are_named_as_overflow(self, demos, tmp_path):
        states = demos.states.astype(np.float64)
        states[5, 1] = 1e39  # finite, but not in float32
        np.savez(tmp_path / "d.npz", episode_0=states)
        with pytest.raises(
            DemoFormatError, match=r"array 'episode_0', state 5, feature 1 is 1e\+39, which overflows float32"
        ):
            load_demos(tmp_path / "d.npz")
        frame = pd.DataFrame({"episode": 0, "step": range(len(states)), **{f"obs_{j}": states[:, j] for j in range(5)}})
        frame.to_csv(tmp_path / "d.csv", index=False)
        with pytest.raises(
            DemoFormatError, match=r"state 5, feature 1 \(column obs_1\) is 1e\+39, which overflows float32"
        ):
            load_demos(tmp_path / "d.csv")

    def test_states_without_features(self, tmp_path):
        np.savez(tmp_path / "d.npz", episode_0=np.zeros((50, 0)))
        with pytest.raises(DemoFormatError, match=r"array 'episode_0' has shape \(50, 0\): no features"):
            load_demos(tmp_path / "d.npz")

    def test_fractional_episode_or_step_ids(self, tmp_path):
        frame = pd.DataFrame({"episode": [0, 0, 0.5, 0.5], "step": [0, 1, 0, 1], "obs_0": [1.0, 2.0, 3.0, 4.0]})
        frame.to_csv(tmp_path / "d.csv", index=False)
        with pytest.raises(DemoFormatError, match=r"d.csv: column 'episode' must hold integers, got 0.5 in row 2"):
            load_demos(tmp_path / "d.csv")
        frame["episode"], frame["step"] = [0, 0, 1, 1], [0, 1.25, 0, 1]
        frame.to_parquet(tmp_path / "d.parquet")
        with pytest.raises(DemoFormatError, match=r"column 'step' must hold integers, got 1.25"):
            load_demos(tmp_path / "d.parquet")

    def test_a_directory_is_not_a_demonstration_file(self, tmp_path):
        (tmp_path / "x.npz").mkdir()
        with pytest.raises(DemoFormatError, match=r"x.npz' is a directory, not a file"):
            load_demos(tmp_path / "x.npz")

    def test_all_nan_feature(self, demos, tmp_path):
        states = demos.states.copy()
        states[:, 1] = np.nan
        Demonstrations(states, demos.episode_lengths).save(tmp_path / "d.npz")
        with pytest.raises(DemoFormatError, match=r"feature\(s\) \[1\] are NaN .* in every state"):
            load_demos(tmp_path / "d.npz")
        # ... which dropping the feature cures.
        assert load_demos(tmp_path / "d.npz", drop_features=[1]).obs_dim == 4

    def test_all_empty_episodes(self, tmp_path):
        np.savez(tmp_path / "d.npz", episode_0=np.zeros((0, 3)))
        with pytest.raises(DemoFormatError, match="all episodes are empty"):
            load_demos(tmp_path / "d.npz")

    def test_inconsistent_episode_lengths_in_constructor(self):
        with pytest.raises(DemoFormatError, match="must be >= 0 and sum to the number of states"):
            Demonstrations(np.zeros((5, 2)), np.array([2, 2]))


class TestMinari:
    @pytest.fixture
    def local_dataset(self, tmp_path, monkeypatch):
        """A real local Minari dataset (HDF5), written with Minari's own storage API."""
        import gymnasium as gym

        minari = pytest.importorskip("minari")
        from minari.data_collector.episode_buffer import EpisodeBuffer
        from minari.dataset.minari_storage import MinariStorage

        monkeypatch.setenv("MINARI_DATASETS_PATH", str(tmp_path))
        env = gym.make("Pendulum-v1")
        root = tmp_path / "test" / "pendulum-v0" / "data"
        root.mkdir(parents=True)
        storage = MinariStorage.new(
            str(root), observation_space=env.observation_space, action_space=env.action_space, env_spec=env.spec
        )
        rng = np.random.default_rng(0)
        episodes = [rng.normal(size=(t + 1, 3)).astype(np.float32) for t in (20, 10)]
        storage.update_episodes(
            [
                EpisodeBuffer(
                    id=i,
                    observations=obs,
                    actions=rng.normal(size=(len(obs) - 1, 1)).astype(np.float32),
                    rewards=[0.0] * (len(obs) - 1),
                    terminations=[False] * (len(obs) - 1),
                    truncations=[False] * (len(obs) - 2) + [True],
                    infos={},
                )
                for i, obs in enumerate(episodes)
            ]
        )
        storage.update_metadata(
            {"dataset_id": "test/pendulum-v0", "minari_version": minari.__version__, "algorithm_name": "random"}
        )
        return episodes

    def test_loads_a_local_dataset(self, local_dataset):
        demos = load_demos("minari:test/pendulum-v0", gap=2)
        assert demos.episode_lengths.tolist() == [11, 6]
        np.testing.assert_array_equal(demos.episode(1), local_dataset[1][::2])
        assert demos.source == "minari:test/pendulum-v0"

    def test_missing_dataset_is_not_downloaded(self, tmp_path, monkeypatch):
        pytest.importorskip("minari")
        monkeypatch.setenv("MINARI_DATASETS_PATH", str(tmp_path))
        with pytest.raises(DemoFormatError, match="cannot open the local Minari dataset .* nothing is downloaded"):
            load_demos("minari:mujoco/hopper/expert-v0")
