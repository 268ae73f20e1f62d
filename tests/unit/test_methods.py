"""rllib_moeguide.methods: each method declared once -- what it needs, where it runs, how it composes the reward."""

import numpy as np
import pytest
import torch

from rllib_moeguide.methods import METHODS, Method, get_method, method_names, register_method


def test_the_papers_methods_and_what_each_declares():
    table = {
        name: (
            m.intrinsic,
            m.env_weight,
            m.decays,
            m.pretrains_by_default,
            m.must_pretrain,
            m.default_beta0,
            m.algorithms,
        )
        for name, m in METHODS.items()
        if name in ("er", "moe_guide", "ir", "er_pretrain", "ir_pretrain", "er_rnd", "er_icm")
    }
    assert table == {
        "er": (None, 1.0, True, False, False, 1.0, ("sac", "dqn", "ppo")),
        "moe_guide": ("similarity", 1.0, True, True, False, 1.0, ("sac", "dqn", "ppo")),
        "ir": ("similarity", 0.0, False, False, False, 1.0, ("sac", "dqn", "ppo")),
        "er_pretrain": (None, 1.0, True, True, True, 1.0, ("sac", "ppo")),
        "ir_pretrain": ("similarity", 0.0, False, True, True, 1.0, ("sac", "ppo")),
        "er_rnd": ("rnd", 1.0, True, False, False, 0.01, ("sac",)),
        "er_icm": ("icm", 1.0, True, False, False, 0.01, ("sac",)),
    }
    assert method_names()[:7] == ["er", "moe_guide", "ir", "er_rnd", "er_icm", "er_pretrain", "ir_pretrain"]
    assert method_names("dqn") == ["er", "moe_guide", "ir"] and "er_rnd" not in method_names("ppo")


def test_compose_is_the_papers_formula_exactly_for_numbers_arrays_and_tensors():
    r_env, r_int, beta = np.float32([-1.25, 3.5]), np.float32([0.5, 1.0]), np.float32(0.368)
    np.testing.assert_array_equal(get_method("moe_guide").compose(r_env, r_int, beta), r_env + beta * r_int)
    np.testing.assert_array_equal(get_method("ir").compose(r_env, r_int, beta), beta * r_int)
    np.testing.assert_array_equal(
        get_method("er").compose(r_env, r_int, beta), r_env
    )  # no intrinsic reward: r_env as it is
    assert get_method("er_rnd").compose(2.0, 10.0, 0.01) == 2.0 + 0.01 * 10.0
    t = torch.tensor([1.0, -2.0])
    assert torch.equal(get_method("ir_pretrain").compose(t, torch.tensor([0.5, 0.25]), 1.0), torch.tensor([0.5, 0.25]))
    assert get_method("moe_guide").beta(lambda t: 0.5**t, 2) == 0.25
    assert get_method("ir").beta(type("S", (), {"beta0": 3.0})(), 10**6) == 3.0  # no decay


def test_a_method_of_ones_own_is_one_declaration():
    half = Method("half_env_test", "0.5 r_env + beta_t R_sim", intrinsic="similarity", env_weight=0.5)
    try:
        assert register_method(half) is half and get_method("half_env_test") is half
        assert half.compose(2.0, 1.0, 0.5) == 1.5 and half.uses_similarity and half.keeps_env_reward
        register_method(
            Method("half_env_test", "0.5 r_env + beta_t R_sim", intrinsic="similarity", env_weight=0.5)
        )  # the same: fine
        with pytest.raises(
            ValueError, match="a method named 'half_env_test' is registered already, declared otherwise"
        ):
            register_method(Method("half_env_test", "other", intrinsic="similarity"))
    finally:
        METHODS.pop("half_env_test", None)


@pytest.mark.parametrize(
    "kwargs, message",
    [
        (dict(name=""), "Method.name must be a non-empty string"),
        (
            dict(name="x", intrinsic="count"),
            r"intrinsic must be None or one of \['similarity', 'rnd', 'icm'\], got 'count'",
        ),
        (dict(name="x", algorithms=("td3",)), r"algorithms must be a non-empty subset of \['sac', 'dqn', 'ppo'\]"),
        (dict(name="x", intrinsic="rnd"), "RND/ICM modules train on replayed batches; PPO cannot run them"),
        (dict(name="x", decays=False), "decays=False is about the intrinsic reward's weight; this method pays none"),
    ],
)
def test_bad_declarations_are_refused(kwargs, message):
    with pytest.raises(ValueError, match=message):
        Method(summary="s", **kwargs)


def test_unknown_names_list_the_methods():
    with pytest.raises(ValueError, match=r"unknown method 'moe'; the methods: \['er', 'moe_guide', 'ir'"):
        get_method("moe")
    with pytest.raises(TypeError, match="register_method\\(\\) takes a Method"):
        register_method("er")
