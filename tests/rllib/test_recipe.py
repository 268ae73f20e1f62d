"""The default recipe: ``MoEGuideConfig().environment(E).moe_guide(demos=D)`` alone trains with what won on Swimmer.

Thresholds from the data, steepness 5, novelty 'recent', pretraining for a share of the planned run, a decay that
ends the planned run at the paper's beta_T; the paper's sweep files keep the paper's fixed values.
"""

import glob
import math
import os

import pytest

from rllib_moeguide.rllib.section import AUTO, PAPER_DECAY, PAPER_ENV_STEPS

from .conftest import tiny_swimmer_config

ROOT = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
#: The sweep files generated from the paper's tables (ci/make_tune_configs.py).
PAPER_FILES = ("perfect", "imperfect", "sparse", "decay", "lmin", "gaps", "experts", "rnd_icm")


def swimmer(**moe_guide):
    from rllib_moeguide import MoEGuideConfig

    return MoEGuideConfig().environment("Swimmer-v5").moe_guide(**{"demos": "shipped:Swimmer-v5", **moe_guide})


class TestDefaults:
    def test_demos_alone_validate_and_resolve_to_the_recipe(self):
        config = swimmer()
        config.validate()  # no thresholds given: once refused "needs both thresholds"
        assert config.resolved_thresholds() == (AUTO, AUTO)
        assert config.steepness == 5.0 and config.scale == 1.0 and config.resolved_beta0() == 1.0
        assert config.resolved_novelty() == "recent" and config.novelty_window == 25
        # No planned length: the paper's 1M steps, its decay, a tenth of it pretraining.
        assert config.resolved_planned_env_steps() == PAPER_ENV_STEPS
        assert config.resolved_decay() == pytest.approx(PAPER_DECAY, abs=1e-15)
        assert config.resolved_pretrain_steps() == 100_000

    @pytest.mark.parametrize("planned", [3_000, 100_000, 2_000_000])
    def test_auto_decay_and_pretraining_follow_the_planned_length(self, planned):
        config = swimmer(planned_env_steps=planned)
        config.validate()
        decay = config.resolved_decay()
        # beta at the end of the planned run is the paper's beta at the end of its 1M steps.
        assert math.log(decay) * planned == pytest.approx(math.log(PAPER_DECAY) * PAPER_ENV_STEPS, rel=1e-9)
        assert config.resolved_pretrain_steps() == round(0.1 * planned)
        assert swimmer(planned_env_steps=planned, pretrain_fraction=0.25).resolved_pretrain_steps() == round(
            0.25 * planned
        )
        assert swimmer(planned_env_steps=planned, pretrain_fraction=0).resolved_pretrain_steps() == 0

    def test_100k_is_the_swimmer_arm_that_won(self):
        config = swimmer(planned_env_steps=100_000)
        assert config.resolved_decay() == pytest.approx(0.99999, abs=1e-10)  # repro_swimmer.yaml's decay
        assert config.resolved_pretrain_steps() == 10_000  # and its pretrain_steps

    def test_given_values_win_over_the_defaults(self):
        config = swimmer(
            planned_env_steps=100_000,
            l_min=0.01,
            l_max=0.1,
            steepness=20,
            decay=0.999999,
            pretrain_steps=0,
            novelty=None,
        )
        config.validate()
        assert config.resolved_thresholds() == (0.01, 0.1)
        assert (
            config.resolved_decay() == 0.999999
            and config.resolved_pretrain_steps() == 0
            and config.resolved_novelty() is None
        )
        # Numeric thresholds: no novelty by default (the paper's method).
        assert swimmer(l_min=0.01, l_max=0.1).resolved_novelty() is None

    @pytest.mark.parametrize(
        "method, pretrain, thresholds",
        [
            ("moe_guide", 10_000, (AUTO, AUTO)),
            ("er_pretrain", 10_000, (None, None)),
            ("ir_pretrain", 10_000, (AUTO, AUTO)),
            ("ir", 0, (AUTO, AUTO)),
            ("er", 0, (None, None)),
            ("er_rnd", 0, (None, None)),
            ("er_icm", 0, (None, None)),
        ],
    )
    def test_which_methods_pretrain_and_calibrate_by_default(self, method, pretrain, thresholds):
        config = swimmer(method=method, planned_env_steps=100_000)
        config.validate()
        assert config.resolved_pretrain_steps() == pretrain
        assert config.resolved_thresholds() == thresholds
        # ER-type methods fit no model unless thresholds are given (R_sim is then only logged).
        assert config.uses_similarity == (thresholds != (None, None))

    def test_an_env_that_cannot_be_reset_to_demo_states_does_not_pretrain(self, pendulum_demos):
        from rllib_moeguide import MoEGuideConfig

        config = MoEGuideConfig().environment("Pendulum-v1").moe_guide(demos=pendulum_demos, planned_env_steps=1000)
        config.validate()
        assert config.resolved_pretrain_steps() == 0
        assert (
            "pretraining auto -> 0 env steps (env 'Pendulum-v1' cannot be reset to demonstration states"
            in config.recipe_summary()
        )
        bad = MoEGuideConfig().environment("Pendulum-v1").moe_guide(method="er_pretrain", demos=pendulum_demos)
        with pytest.raises(
            ValueError,
            match=r"moe_guide\(pretrain_steps='auto'\): method 'er_pretrain' pretrains: set pretrain_steps > 0 "
            r"\(resolved to 0: env 'Pendulum-v1' cannot be reset",
        ):
            bad.validate()

    def test_recipe_summary_states_every_resolved_value(self):
        line = swimmer(planned_env_steps=100_000).recipe_summary()
        assert line == (
            "MoE-GUIDE: method moe_guide; planned 100,000 env steps; beta0 1, decay 0.99999 (auto): beta 0.368 "
            "at 100,000 "
            "env steps; pretraining auto -> 10,000 env steps (0.1 of the plan); thresholds auto / auto, steepness 5, "
            "scale 1; novelty recent (window 25)"
        )
        assert "(planned_env_steps not set: the paper's budget)" in swimmer().recipe_summary()
        assert (
            swimmer(method="er").recipe_summary()
            == "MoE-GUIDE: method er; planned 1,000,000 env steps (planned_env_steps not set: the paper's "
            "budget); pretraining auto -> 0 env steps (method 'er' does not pretrain by default)"
        )

    @pytest.mark.parametrize(
        "key, value, message",
        [
            ("planned_env_steps", 0, "must be an integer >= 1"),
            ("planned_env_steps", 1.5, "must be an integer >= 1"),
            ("planned_env_steps", "long", "must be an integer >= 1"),
            ("pretrain_fraction", 1.5, r"must be a number in \[0, 1\]"),
            ("pretrain_fraction", -0.1, r"must be a number in \[0, 1\]"),
            ("pretrain_steps", "lots", "must be an integer >= 0 .* or 'auto'"),
            ("pretrain_steps", -1, "must be an integer >= 0 .* or 'auto'"),
            ("decay", "fast", r"must be a number in \(0, 1\] or 'auto'"),
            ("decay", 1.5, "decay"),
        ],
    )
    def test_bad_values_name_the_key_and_what_is_allowed(self, key, value, message):
        with pytest.raises(
            ValueError, match=rf"moe_guide\({key}={value!r}\): {message}" if key != "decay" or value != 1.5 else message
        ):
            swimmer(**{key: value}).validate()

    def test_dqn_resolves_auto_pretraining_to_off(self):
        from rllib_moeguide.rllib import MoEGuideDQNConfig

        config = MoEGuideDQNConfig().environment("rllib_moeguide/GridWorld-v0").moe_guide(method="er")
        config.validate()
        assert config.resolved_pretrain_steps() == 0
        with pytest.raises(ValueError, match=r"pretrain_steps=10\): pretraining is SAC-only"):
            MoEGuideDQNConfig().environment("rllib_moeguide/GridWorld-v0").moe_guide(
                method="er", pretrain_steps=10
            ).validate()


def test_paper_sweep_files_keep_the_papers_fixed_values():
    """Every guided trial of the files made from the paper's tables states its thresholds, steepness and decay, and
    pretrains only where the file says so: no default of this package's recipe leaks into them."""
    from rllib_moeguide.tune.sweep import load_sweep, validated_config

    checked = 0
    for name in PAPER_FILES:
        for trial in load_sweep(os.path.join(ROOT, "tune_configs", f"{name}.yaml"), validate_configs=False).trials:
            given = trial["sections"]["moe_guide"]
            config = validated_config(trial)
            if config.method in ("moe_guide", "ir", "ir_pretrain"):
                assert {"l_min", "l_max", "steepness", "decay"} <= set(given), (name, trial["label"])
                assert config.resolved_novelty() is None
                checked += 1
            if config.method in ("er_rnd", "er_icm"):
                assert "decay" in given, (name, trial["label"])
            assert config.resolved_pretrain_steps() == given.get("pretrain_steps", 0), (name, trial["label"])
    assert checked > 100


def test_sweeps_plan_the_run_from_stop_env_steps_and_budget_rescales_it(tmp_path):
    from rllib_moeguide.tune.sweep import load_sweep, rescale_schedules, validated_config

    spec = load_sweep(os.path.join(ROOT, "tune_configs", "reduced.yaml"))
    moe = [t for t in spec.trials if t["label"] == "MoE-GUIDE" and t["sections"]["environment"]["env"] == "Hopper-v5"]
    assert len(moe) == 3 and all(t["sections"]["moe_guide"]["planned_env_steps"] == 100_000 for t in moe)
    config = validated_config(moe[0])
    assert config.resolved_pretrain_steps() == 10_000 and config.resolved_decay() == pytest.approx(0.99999, abs=1e-10)
    assert config.store_buffer_in_checkpoints is True  # a sweep's trials keep their buffers
    changes = rescale_schedules(spec, 0.1)
    assert changes[spec.trials.index(moe[0])] == {
        "planned_env_steps": (100_000, 10_000)
    }  # 'auto' values follow the plan
    config = validated_config(moe[0])
    assert config.resolved_pretrain_steps() == 1_000 and config.resolved_decay() == pytest.approx(
        0.999999**100, rel=1e-12
    )
    off = tmp_path / "off.yaml"
    off.write_text(
        open(os.path.join(ROOT, "tune_configs", "smoke.yaml"))
        .read()
        .replace("training: {", "training: {store_buffer_in_checkpoints: false, ")
    )
    assert validated_config(load_sweep(str(off)).trials[0]).store_buffer_in_checkpoints is False


@pytest.mark.rllib
def test_the_default_recipe_trains_on_swimmer(ray_session, capsys):
    """A real build with nothing but the demos (and a short plan): pretraining runs for a tenth of the plan, beta
    follows the auto decay, R_sim is paid, and the resolved values are printed where the run starts."""
    algo = tiny_swimmer_config(planned_env_steps=2000).build_algo()
    try:
        said = capsys.readouterr().out
        assert "MoE-GUIDE: method moe_guide; planned 2,000 env steps; beta0 1, decay" in said
        assert "pretraining auto -> 200 env steps (0.1 of the plan)" in said and "novelty recent (window 25)" in said
        assert "MoE-GUIDE: auto thresholds l_min=" in said
        assert (
            "rewarded at steepness 5: " in said and "% of random-policy states)" in said
        )  # what the band pays, at the start
        assert (
            "the band pays per state (mean R_sim / scale): held-out demo " in said
        )  # ... and for the poses held still
        assert "demonstrated poses held still (velocities zeroed) " in said
        first = algo.train()
        assert first["moe_guide"]["pretraining"] == 1.0  # 100 of 200 env steps
        for _ in range(2):
            result = algo.train()
        steps = result["moe_guide"]["env_steps"]
        assert result["moe_guide"]["pretraining"] == 0.0 and steps >= 300
        assert result["moe_guide"]["beta"] == pytest.approx(algo.config.resolved_decay() ** steps, rel=1e-9)
        assert result["moe_guide"]["num_r_sim_computed_lifetime"] == steps
    finally:
        algo.stop()


def test_every_paper_file_is_named_here():
    generated = sorted(
        os.path.basename(p)[:-5]
        for p in glob.glob(os.path.join(ROOT, "tune_configs", "*.yaml"))
        if open(p).readline().startswith("# Generated by ci/make_tune_configs.py")
    )
    assert generated == sorted(PAPER_FILES)


def test_demos_of_another_env_are_refused_by_validate_before_any_fit(capsys):
    """Swimmer (8 features) with Hopper's demonstrations (11): validate() says so; the build once fitted first."""
    with pytest.raises(
        ValueError,
        match=r"moe_guide\(demos='shipped:Hopper-v5'\): the demonstrations have 11 features but env "
        r"'Swimmer-v5' has 8 observation features",
    ):
        swimmer(demos="shipped:Hopper-v5").validate()
    with pytest.raises(ValueError, match=r"have 9 features after drop_features=\[0, 1\] but env 'Hopper-v5' has 11"):
        from rllib_moeguide import MoEGuideConfig

        MoEGuideConfig().environment("Hopper-v5").moe_guide(demos="shipped:Hopper-v5", drop_features=[0, 1]).validate()
    assert "fitting" not in capsys.readouterr().out
