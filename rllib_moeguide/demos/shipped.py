"""Demonstrations and oscillator parameters shipped in the package (``rllib_moeguide/demos/data``).

Made by ``ci/make_shipped_demos.sh`` (command, seed and returns in each ``.npz.json``
provenance file). They are open-loop oscillator experts: Swimmer's uses the paper's
settings and is close to the paper's expert; the others come from a few CPU minutes of
black-box search and are *imperfect* experts, far below the paper's SAC/CILO experts
(see README, "Shipped demonstrations").
"""

from __future__ import annotations

import json
import os

__all__ = ["DATA_DIR", "shipped_demo_path", "shipped_oscillator_params", "shipped_demos"]

DATA_DIR = os.path.join(os.path.dirname(os.path.abspath(__file__)), "data")


def _env_stem(env_id: str) -> str:
    return env_id.split("/")[-1].split("-")[0].lower()


def shipped_demos() -> dict[str, str]:
    """Env stem (e.g. ``"hopper"``) -> path of its shipped demonstration file."""
    if not os.path.isdir(DATA_DIR):
        return {}
    return {name.split("_")[0]: os.path.join(DATA_DIR, name) for name in sorted(os.listdir(DATA_DIR)) if name.endswith(".npz")}


def shipped_demo_path(env_id: str) -> str:
    """Path of the shipped demonstrations for ``env_id`` (e.g. ``"Hopper-v5"``; sparse ids map to their dense env)."""
    stem = _env_stem(env_id).removeprefix("sparse")
    available = shipped_demos()
    if stem not in available:
        raise ValueError(f"no shipped demonstrations for {env_id!r}; available: {sorted(available)}")
    return available[stem]


def shipped_oscillator_params(env_id: str) -> dict:
    """Oscillator parameters found by ``python -m rllib_moeguide.demos search`` for ``env_id``."""
    path = os.path.join(DATA_DIR, "oscillators", f"{_env_stem(env_id)}.json")
    if not os.path.isfile(path):
        raise ValueError(f"no shipped oscillator parameters for {env_id!r} (looked for {path}); run `python -m rllib_moeguide.demos search`")
    with open(path) as handle:
        return json.load(handle)["params"]
