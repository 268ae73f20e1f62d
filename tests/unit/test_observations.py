"""observation_names: the names match what the real MuJoCo envs put at each index."""

import gymnasium as gym
import numpy as np
import pytest

import rllib_moeguide.envs  # noqa: F401  (registers the sparse variants)
from rllib_moeguide.envs.observations import observation_names

# Leading qpos entries the v5 observation leaves out (x; Swimmer and Ant also y).
EXCLUDED = {"Swimmer-v5": 2, "Hopper-v5": 1, "Walker2d-v5": 1, "HalfCheetah-v5": 1, "Ant-v5": 2}


@pytest.mark.parametrize("env_id", sorted(EXCLUDED))
def test_each_name_is_the_feature_the_env_observes_there(env_id):
    env = gym.make(env_id)
    try:
        env.reset(seed=0)
        base = env.unwrapped
        nq, nv = base.model.nq, base.model.nv
        qpos = 0.01 * np.arange(1, nq + 1)
        if env_id == "Ant-v5":
            qpos[3:7] = [1.0, 0.0, 0.0, 0.0]  # a unit quaternion
        qvel = 0.1 * np.arange(1, nv + 1)
        base.set_state(qpos, qvel)
        obs = base._get_obs()
        names = observation_names(env_id, obs.shape[0])
        assert len(names) == obs.shape[0] and not any(n.startswith("s[") for n in names)
        skip = EXCLUDED[env_id]
        for i, name in enumerate(names):
            if name.startswith("cfrc_ext"):
                continue
            position = i < nq - skip
            expected = qpos[skip + i] if position else qvel[i - (nq - skip)]
            assert obs[i] == pytest.approx(expected), (env_id, i, name)
            # positions first, then velocities: every velocity's name starts with v or w (Ant's angular ones)
            assert (name[0] in "vw" and name not in ("qw",)) == (not position), (env_id, i, name)
        # the joints' names follow the model's joint order
        joints = [base.model.joint(j).name for j in range(base.model.njnt)]
        if env_id in ("Hopper-v5", "Walker2d-v5", "HalfCheetah-v5", "Ant-v5"):
            ours = [n for n in names[: nq - skip] if n not in ("z", "angle", "qw", "qx", "qy", "qz")]
            theirs = [j for j in joints if j not in ("rootx", "rootz", "rooty", "root")]
            normalise = lambda n: n.replace("_joint", "").replace("_left", "_l").replace("_", "")  # noqa: E731
            assert [normalise(n.removesuffix("_r")) for n in ours] == [normalise(j) for j in theirs]
    finally:
        env.close()


def test_sparse_variants_share_their_dense_bodys_names():
    for env_id, dense in [
        ("rllib_moeguide/SparseAnt-v5", "Ant-v5"),
        ("rllib_moeguide/SparseWalker2d-v5", "Walker2d-v5"),
        ("rllib_moeguide/SparseHalfCheetah-v5", "HalfCheetah-v5"),
    ]:
        dim = gym.make(env_id).observation_space.shape[0]
        assert observation_names(env_id, dim) == observation_names(dense, dim)
        assert not observation_names(env_id, dim)[0].startswith("s[")


def test_unknown_envs_and_other_lengths_get_index_names_not_wrong_ones():
    assert observation_names("CartPole-v1", 3) == ["s[0]", "s[1]", "s[2]"]
    assert observation_names("Ant-v5", 27)[13] == "vx"  # Ant without contact forces
    assert observation_names("Hopper-v5", 12) == [f"s[{i}]" for i in range(12)]  # e.g. x included: names would shift


def test_feature_indices_take_names_and_indices_and_say_what_exists():
    from rllib_moeguide.envs.observations import feature_indices
    from rllib_moeguide.envs.reset import velocity_features

    names = observation_names("HalfCheetah-v5", 17)
    velocities = velocity_features("HalfCheetah-v5")
    assert (
        feature_indices(names[velocities], "HalfCheetah-v5", 17) == list(range(17))[velocities]
    )  # the 9 velocities by name
    assert feature_indices(["vx", 0, -1], "HalfCheetah-v5", 17) == [8, 0, 16]
    assert feature_indices([2], "CartPole-v1", 4) == [2]
    with pytest.raises(
        ValueError, match=r"'speed' is not a feature of Swimmer-v5 \(its 8 features: \['angle', 'joint1'"
    ):
        feature_indices(["speed"], "Swimmer-v5", 8)
    with pytest.raises(ValueError, match="index 8 out of range for the 8 features of Swimmer-v5"):
        feature_indices([8], "Swimmer-v5", 8)
    with pytest.raises(ValueError, match="names a feature twice"):
        feature_indices(["vx", 3], "Swimmer-v5", 8)
    with pytest.raises(ValueError, match="must be a list of feature names or indices"):
        feature_indices("vx", "Swimmer-v5", 8)


def test_velocity_features_makes_each_env_once_and_keys_on_its_kwargs(monkeypatch):
    import gymnasium as gym

    from rllib_moeguide.envs import reset

    made = []
    real_make = gym.make

    def counting_make(env_id, **kwargs):
        made.append((env_id, kwargs))
        return real_make(env_id, **kwargs)

    monkeypatch.setattr(reset, "_VELOCITY_FEATURES", {})
    monkeypatch.setattr(reset.gym, "make", counting_make)
    assert reset.velocity_features("HalfCheetah-v5") == slice(8, 17)
    assert reset.velocity_features("HalfCheetah-v5") == slice(8, 17)
    assert len(made) == 1  # the second answer is remembered
    # the root's x observed: every velocity one feature later -- a separate answer, not the remembered one
    assert reset.velocity_features("HalfCheetah-v5", exclude_current_positions_from_observation=False) == slice(9, 18)
    assert len(made) == 2
