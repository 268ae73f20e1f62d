"""Names of the MuJoCo locomotion envs' observation features (Gymnasium v5, default options).

What the calibration tool and ``bench/guidance.py`` print when they say which features carry the
similarity model's loss ("thigh 38 %" reads better than "[2] 38 %"). The layouts are Gymnasium's
v5 observation tables with the default ``exclude_current_positions_from_observation=True`` (the x
(and Ant's y) position left out: position coordinates first, then velocities); the sparse variants
(``rllib_moeguide/Sparse*-v5``) observe the same. Ant-v5's default observation ends with the 78
contact-force components (``cfrc_ext``, 13 bodies x 6).

>>> observation_names("Hopper-v5", 11)[5]
'vx'
>>> observation_names("CartPole-v1", 4)
['s[0]', 's[1]', 's[2]', 's[3]']
>>> feature_indices(["vx", "vangle", 0], "Swimmer-v5", 8)
[3, 5, 0]
"""

from __future__ import annotations

__all__ = ["observation_names", "feature_indices"]

_LAYOUTS = {
    "Swimmer": ["angle", "joint1", "joint2", "vx", "vy", "vangle", "vjoint1", "vjoint2"],
    "Hopper": ["z", "angle", "thigh", "leg", "foot", "vx", "vz", "vangle", "vthigh", "vleg", "vfoot"],
    "Walker2d": [
        "z",
        "angle",
        "thigh_r",
        "leg_r",
        "foot_r",
        "thigh_l",
        "leg_l",
        "foot_l",
        "vx",
        "vz",
        "vangle",
        "vthigh_r",
        "vleg_r",
        "vfoot_r",
        "vthigh_l",
        "vleg_l",
        "vfoot_l",
    ],
    "HalfCheetah": [
        "z",
        "angle",
        "bthigh",
        "bshin",
        "bfoot",
        "fthigh",
        "fshin",
        "ffoot",
        "vx",
        "vz",
        "vangle",
        "vbthigh",
        "vbshin",
        "vbfoot",
        "vfthigh",
        "vfshin",
        "vffoot",
    ],
    "Ant": [
        "z",
        "qw",
        "qx",
        "qy",
        "qz",
        "hip1",
        "ankle1",
        "hip2",
        "ankle2",
        "hip3",
        "ankle3",
        "hip4",
        "ankle4",
        "vx",
        "vy",
        "vz",
        "wx",
        "wy",
        "wz",
        "vhip1",
        "vankle1",
        "vhip2",
        "vankle2",
        "vhip3",
        "vankle3",
        "vhip4",
        "vankle4",
    ],
}


def _body(env_id: str) -> str:
    name = env_id.split("/")[-1].split(":")[-1].split("-")[0]
    return name[len("Sparse") :] if name.startswith("Sparse") else name


def observation_names(env_id: str, dim: int) -> list[str]:
    """``dim`` names for ``env_id``'s observation features; ``s[i]`` where the layout is unknown.

    A known body whose observation has another length (other env options) gets ``s[i]`` names
    too, rather than names that may be wrong.
    """
    names = list(_LAYOUTS.get(_body(env_id), []))
    if _body(env_id) == "Ant" and dim == len(names) + 78:
        names += [f"cfrc_ext[{i}]" for i in range(78)]
    if len(names) != dim:
        return [f"s[{i}]" for i in range(dim)]
    return names


def feature_indices(features, env_id: str, dim: int, what: str = "features") -> list[int]:
    """Indices of ``features`` -- names from :func:`observation_names` (``"vx"``) or indices -- among ``dim`` features.

    Raises:
        ValueError: an unknown name (the message lists the env's names), an index out of range, a feature named twice.
    """
    names = observation_names(env_id, dim)
    if isinstance(features, (str, int)) or not isinstance(features, (list, tuple)):
        raise ValueError(f"{what} must be a list of feature names or indices, got {features!r}")
    indices = []
    for feature in features:
        if isinstance(feature, str):
            if feature not in names:
                raise ValueError(f"{what}: {feature!r} is not a feature of {env_id} (its {dim} features: {names})")
            indices.append(names.index(feature))
        elif isinstance(feature, int) and not isinstance(feature, bool):
            if not -dim <= feature < dim:
                raise ValueError(f"{what}: index {feature} out of range for the {dim} features of {env_id}")
            indices.append(feature % dim)
        else:
            raise ValueError(f"{what}: {feature!r} is neither a feature name nor an index")
    if len(set(indices)) != len(indices):
        raise ValueError(f"{what}={list(features)} names a feature twice")
    return indices
