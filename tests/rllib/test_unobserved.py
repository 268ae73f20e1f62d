"""Demonstrations that miss features: ``.moe_guide(unobserved_features=..., unobserved_fraction=...)``.

Validated before any fit; applied to the demonstrations before the fit (and pretraining); a feature no demonstration
observes enters no state's loss, so R_sim does not depend on it; recorded in the model's provenance and the recipe line.
"""

import pickle

import numpy as np
import pytest

from .conftest import tiny_swimmer_config

SWIMMER_VELOCITIES = ["vx", "vy", "vangle", "vjoint1", "vjoint2"]


def swimmer(**moe_guide):
    from rllib_moeguide import MoEGuideConfig

    settings = {
        "demos": "shipped:Swimmer-v5",
        "gap": 5,
        "num_experts": 1,
        "bottleneck": 3,
        "similarity_epochs": 100,
        "calibration_episodes": 1,
        **moe_guide,
    }
    return MoEGuideConfig().environment("Swimmer-v5").moe_guide(**settings)


@pytest.mark.parametrize(
    "settings, message",
    [
        (
            dict(unobserved_features=["speed"]),
            r"unobserved_features=\['speed'\]\): 'speed' is not a feature of Swimmer-v5 "
            r"\(its 8 features: \['angle', 'joint1'",
        ),
        (
            dict(unobserved_features=[8]),
            r"unobserved_features=\[8\]\): index 8 out of range for the 8 features of Swimmer-v5",
        ),
        (dict(unobserved_features="vx"), r"unobserved_features='vx'\): must be a list of feature names"),
        (dict(unobserved_features=["vx", "vx"]), r"unobserved_features=\['vx', 'vx'\]\): names a feature twice"),
        (dict(unobserved_features=list(range(8))), r"leaves none of the 8 features observed"),
        (dict(unobserved_fraction=1.0), r"unobserved_fraction=1.0\): must be a number in \[0, 1\)"),
        (dict(unobserved_fraction=-0.2), r"unobserved_fraction=-0.2\): must be a number in \[0, 1\)"),
        (dict(unobserved_fraction="half"), r"unobserved_fraction='half'\): must be a number in \[0, 1\)"),
        (
            dict(demos=None, method="er", unobserved_fraction=0.3),
            r"unobserved_fraction=0.3\): hides features of the demonstrations: give demos",
        ),
        (
            dict(similarity_model_path="model.pt", unobserved_features=["vx"]),
            r"the model of similarity_model_path is fitted already",
        ),
    ],
)
def test_bad_settings_are_refused_by_validate_with_the_key_the_value_and_what_is_allowed(settings, message, capsys):
    with pytest.raises(ValueError, match=message):
        swimmer(**settings).validate()
    assert "fitting" not in capsys.readouterr().out  # before any expensive work


def test_the_recipe_line_says_what_the_demonstrations_miss():
    line = swimmer(unobserved_features=["vx", 4], unobserved_fraction=0.3, planned_env_steps=100_000).recipe_summary()
    assert (
        "demonstrations without 2 feature(s) ['vx', 4]; each demonstration feature missing in 30% of the states" in line
    )
    assert "demonstrations without" not in swimmer().recipe_summary()


def test_r_sim_does_not_depend_on_a_feature_no_demonstration_observes(tmp_path, capsys):
    """Velocities unobserved, 'auto' thresholds: the band is calibrated on such data, and an agent's R_sim (and its
    novelty region) is the same whatever its velocities are."""
    from rllib_moeguide.rllib.pieces import build_regions, build_similarity_reward, load_section_demos

    config = swimmer(unobserved_features=SWIMMER_VELOCITIES, similarity_cache_dir=str(tmp_path))
    config.validate()
    demos = load_section_demos(config)
    assert demos.unobserved == (3, 4, 5, 6, 7) and np.isnan(demos.states[:, 3:]).all()
    assert not np.isnan(demos.states[:, :3]).any()
    similarity = build_similarity_reward(config, demos)
    said = capsys.readouterr().out
    assert "5 feature(s) unobserved [3, 4, 5, 6, 7]" in said and "MoE-GUIDE: auto thresholds l_min=" in said
    model = similarity.model
    assert model.unobserved_features == (3, 4, 5, 6, 7) and model.fit_info["unobserved_features"] == [3, 4, 5, 6, 7]
    assert 0 < similarity.mapping.l_min < similarity.mapping.l_max
    from rllib_moeguide.demos import load_demos

    agent = load_demos("shipped:Swimmer-v5").states[::7][:100].copy()  # full observations, as the agent sees them
    rewards = similarity(agent)
    assert rewards.max() > 0  # demonstrated poses are paid
    rng = np.random.default_rng(0)
    moved = agent.copy()
    moved[:, 3:] = rng.normal(scale=5.0, size=moved[:, 3:].shape)
    np.testing.assert_array_equal(similarity(moved), rewards)
    regions = build_regions(config, similarity)
    np.testing.assert_array_equal(regions.keys(moved), regions.keys(agent))
    bent = agent.copy()
    bent[:, 1] += 1.0  # an observed joint angle still counts
    assert not np.array_equal(similarity(bent), rewards)
    # A model fitted on the same demonstrations, but told nothing, refuses them (nobody observed the velocities).
    from rllib_moeguide.demos import Demonstrations

    with pytest.raises(ValueError, match=r"feature\(s\) \[3, 4, 5, 6, 7\] are NaN"):
        load_demos(Demonstrations(demos.states, demos.episode_lengths))


def test_a_fraction_of_missing_entries_is_seeded_and_fits(tmp_path):
    from rllib_moeguide.rllib.pieces import build_similarity_reward, load_section_demos

    config = swimmer(unobserved_fraction=0.3, similarity_cache_dir=str(tmp_path))
    config.validate()
    demos = load_section_demos(config)
    np.testing.assert_array_equal(np.isnan(demos.states).sum(axis=0), [300] * 8)  # 30 % of the 1000 states, per feature
    np.testing.assert_array_equal(np.isnan(load_section_demos(config).states), np.isnan(demos.states))  # seeded
    other = load_section_demos(swimmer(unobserved_fraction=0.3, similarity_seed=1))
    assert not np.array_equal(np.isnan(other.states), np.isnan(demos.states))
    similarity = build_similarity_reward(config, demos)
    assert similarity.model.unobserved_features == () and similarity.model.fit_info[
        "missing_fraction"
    ] == pytest.approx(0.3, abs=0.01)


def test_a_sweep_trial_receives_the_declaration_with_its_demonstrations():
    """The driver hands demonstrations over by value (rllib_moeguide.tune.prepare): the declaration travels with
    them."""
    from rllib_moeguide.rllib.pieces import load_section_demos
    from rllib_moeguide.tune.prepare import apply_payload

    demos = load_section_demos(swimmer(unobserved_features=SWIMMER_VELOCITIES))
    payload = pickle.loads(
        pickle.dumps(
            {
                "demos": {
                    "states": demos.states,
                    "episode_lengths": demos.episode_lengths,
                    "source": demos.source,
                    "unobserved": demos.unobserved,
                }
            }
        )
    )
    config = swimmer()
    apply_payload(config, payload)
    assert load_section_demos(config).unobserved == (3, 4, 5, 6, 7)


def test_guided_sac_trains_with_velocity_less_demonstrations(ray_session, capsys):
    """A real build: pretraining starts episodes from demonstrated poses with the env's own reset velocities (no NaN
    reaches the simulator or the agent), and every transition gets its R_sim."""
    algo = tiny_swimmer_config(planned_env_steps=2000, unobserved_features=SWIMMER_VELOCITIES).build_algo()
    try:
        assert "demonstrations without 5 feature(s)" in capsys.readouterr().out
        assert algo.similarity.model.unobserved_features == (3, 4, 5, 6, 7)
        first = algo.train()
        assert first["moe_guide"]["pretraining"] == 1.0
        result = algo.train()
        steps = result["moe_guide"]["env_steps"]
        assert result["moe_guide"]["num_r_sim_computed_lifetime"] == steps
        stored = algo.local_replay_buffer._data  # the fast path's flat buffer
        size = algo.local_replay_buffer._size
        assert (
            size == steps and np.isfinite(stored["obs"][:size]).all() and np.isfinite(stored["next_obs"][:size]).all()
        )
        r_sim = stored["r_sim"][:size]
        assert np.isfinite(r_sim).all() and 0 <= r_sim.min() and r_sim.max() <= 1 and r_sim.max() > 0
    finally:
        algo.stop()
