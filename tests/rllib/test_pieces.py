"""Building the reward pieces: fitted similarity models are cached by content hash and shared."""

import numpy as np

import rllib_moeguide.rllib.pieces as pieces
from rllib_moeguide.demos import Demonstrations
from rllib_moeguide.rllib.pieces import cached_fit
from rllib_moeguide.similarity import MixtureOfAutoencoders


def test_second_request_loads_instead_of_fitting(tmp_path, monkeypatch):
    fits = []
    real_fit = pieces.fit_similarity_model
    monkeypatch.setattr(
        pieces, "fit_similarity_model", lambda model, demos, **kw: (fits.append(1), real_fit(model, demos, **kw))[1]
    )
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


class _SpeedLoss:
    """A similarity model's ``loss`` interface, its loss a known function of the maze ball's velocity (features 2-3)."""

    def __init__(self, wants_speed: float):
        self.wants_speed = wants_speed

    def loss(self, states):
        speed = np.linalg.norm(np.asarray(states, np.float64)[:, 2:4], axis=1)
        return np.abs(speed - self.wants_speed)


class _VelocityLoss:
    """The loss a known function of how far the maze ball's velocity (features 2-3) is from a wanted one."""

    def __init__(self, wants):
        self.wants = np.asarray(wants, np.float64)

    def loss(self, states):
        return np.linalg.norm(np.asarray(states, np.float64)[:, 2:4] - self.wants, axis=1)


def test_the_band_says_what_a_held_pose_earns_against_the_demonstrations():
    from rllib_moeguide.calibration import suggest_thresholds

    rng = np.random.default_rng(0)
    moving = np.concatenate([rng.uniform(-1, 1, (200, 2)), np.tile([0.6, 0.8], (200, 1))], axis=1).astype(
        np.float32
    )  # speed 1
    demos = Demonstrations.from_episodes([moving])
    random_states = rng.uniform(-3, 3, (200, 4)).astype(np.float32)
    env = "rllib_moeguide/PointMaze_UMaze-v0"
    for model, held_pose_pays_as_much in ((_SpeedLoss(1.0), False), (_SpeedLoss(0.0), True)):
        calibration = suggest_thresholds(model.loss(moving), model.loss(random_states), steepness=5)
        said = pieces._band_pays(model, calibration, 5.0, demos, moving, random_states, env)
        assert said.startswith("the band pays per state (mean R_sim / scale): held-out demo ")
        assert ("a held pose earns as much as the demonstrations" in said) is held_pose_pays_as_much
    # A speed-seeking band pays the held poses (speed 0) nothing; held-out demo states in full.
    said = pieces._band_pays(
        _SpeedLoss(1.0),
        suggest_thresholds(np.zeros(10), np.ones(10), steepness=5),
        5.0,
        demos,
        moving,
        random_states,
        env,
    )
    assert "held-out demo 1.00" in said and "held still (velocities zeroed) 0.00" in said
    # It asks for speed, not direction: the motion run backwards is paid in full, and the line says so.
    assert "run backwards (velocities negated) 1.00" in said and "does not tell the demonstrated direction" in said
    # A band that wants the demonstrated velocity itself pays the motion run backwards nothing: no such warning.
    wants = _VelocityLoss([0.6, 0.8])
    calibration = suggest_thresholds(wants.loss(moving), wants.loss(random_states), steepness=5)
    said = pieces._band_pays(wants, calibration, 5.0, demos, moving, random_states, env)
    assert "held-out demo 1.00" in said and "run backwards (velocities negated) 0.0" in said
    assert "direction" not in said
    # An env whose velocity features we cannot tell: nothing to say.
    assert pieces._band_pays(_SpeedLoss(1.0), calibration, 5.0, demos, moving, random_states, "CartPole-v1") is None


class _ZeroLoss:
    """Every state at loss 0: a band that pays anything, a held pose included."""

    def loss(self, states):
        return np.zeros(len(states))


def test_a_stacked_band_that_pays_a_held_pose_names_the_next_frame_offset():
    """HalfCheetah without velocities, stacked at k 1: a held pose paid 0.94 per state (k 2: 0.25). The band line says
    so and names k + 1 -- for a stacked band only; one that asks for the change does not get it."""
    from rllib_moeguide.calibration import suggest_thresholds

    rng = np.random.default_rng(0)
    moving = np.concatenate([rng.uniform(-1, 1, (200, 2)), np.tile([0.6, 0.8], (200, 1))], axis=1)
    stacked = np.concatenate([moving, np.tile([0.0, 0.0, 0.5, 0.5], (200, 1))], axis=1).astype(np.float32)
    demos = Demonstrations.from_episodes([stacked])
    random_states = rng.uniform(-3, 3, (200, 8)).astype(np.float32)
    env = "rllib_moeguide/PointMaze_UMaze-v0"
    calibration = suggest_thresholds(np.zeros(10), np.ones(10), steepness=5)
    said = pieces._band_pays(_ZeroLoss(), calibration, 5.0, demos, stacked, random_states, env, 4, 2)
    assert "a held pose earns 100% of what the demonstrations earn" in said and "try frame_offset=3" in said
    assert "as much as the demonstrations" not in said  # one clause for the held pose, not two

    class _ChangeLoss:  # wants the demonstrated change: a held pose (change 0) is far from it
        def loss(self, states):
            return np.linalg.norm(np.asarray(states, np.float64)[:, 6:8] - 0.5, axis=1)

    said = pieces._band_pays(_ChangeLoss(), calibration, 5.0, demos, stacked, random_states, env, 4, 2)
    assert "held still (velocities zeroed) 0.03" in said  # loss 0.71 of l_max 1: e^(-5 x 0.71)
    assert "frame_offset" not in said and "held pose earns" not in said


def test_a_stacked_band_of_demonstrations_with_their_velocities_says_plain_states_did_better():
    """HalfCheetah's full data stacked ended behind the plain default (issue 59's M2): the band line says so when the
    demonstrations observe the env's velocity features, and not when they are unobserved (what stacking is for)."""
    from rllib_moeguide.calibration import suggest_thresholds

    rng = np.random.default_rng(0)
    moving = np.concatenate([rng.uniform(-1, 1, (200, 2)), np.tile([0.6, 0.8], (200, 1))], axis=1)
    stacked = np.concatenate([moving, np.tile([0.0, 0.0, 0.5, 0.5], (200, 1))], axis=1).astype(np.float32)
    random_states = rng.uniform(-3, 3, (200, 8)).astype(np.float32)
    env = "rllib_moeguide/PointMaze_UMaze-v0"  # the ball's vx, vy are features 2 and 3
    calibration = suggest_thresholds(np.zeros(10), np.ones(10), steepness=5)
    observed = Demonstrations.from_episodes([stacked])
    said = pieces._band_pays(_ZeroLoss(), calibration, 5.0, observed, stacked, random_states, env, 4, 1)
    assert "the demonstrations observe the velocities" in said and "frame_stack=False scores plain states" in said
    assert "5210 ± 502" in said
    blind = observed.hide([2, 3, 6, 7])  # the velocities and their changes never recorded
    said = pieces._band_pays(_ZeroLoss(), calibration, 5.0, blind, blind.states, random_states, env, 4, 1)
    assert "observe the velocities" not in said
    said = pieces._band_pays(_ZeroLoss(), calibration, 5.0, observed.hide([2]), stacked, random_states, env, 4, 1)
    assert "observe the velocities" not in said  # one velocity missing: the change may be what tells it
