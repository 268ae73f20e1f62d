"""Demonstrations and oscillator parameters shipped in the package (``rllib_moeguide/demos/data``).

Each environment has one or more *tiers* of demonstrations, files ``<env stem>_<tier>.npz``
(``-`` in a tier name is ``_`` in the file name) with a ``.npz.json`` provenance file beside
them (command, seed, returns, and for policy demos how long the expert trained):

* ``sac``: rollouts of a SAC expert trained on these machines with ``ci/train_expert.py``
  (far shorter training than the paper's experts: see each provenance and the README);
* ``open-loop``: the open-loop oscillator expert (``ci/make_shipped_demos.sh``). Swimmer's
  uses the paper's settings and is close to the paper's expert; the others come from a few
  CPU minutes of black-box search and are *imperfect* experts;
* ``open-loop-half`` (Swimmer): an *imperfect* oscillator expert at about half the ``open-loop``
  tier's return, found by ``python -m rllib_moeguide.demos search --target-return``
  (``ci/make_shipped_demos.sh``; parameters in ``data/oscillators/swimmer_open_loop_half.json``);
* ``planner``: the point mazes' shortest-path waypoint planner with a PD controller
  (:mod:`rllib_moeguide.demos.planner`, ``ci/make_shipped_demos.sh``), e.g.
  ``"shipped:rllib_moeguide/PointMaze_UMaze-v0"``.

``"shipped:<env id>"`` names an env's best tier (the highest mean return in its provenance);
``"shipped:<env id>@<tier>"`` a given one, e.g. ``"shipped:Hopper-v5@open-loop"``.
Sparse env ids use their dense env's demonstrations.
"""

from __future__ import annotations

import json
import os

__all__ = ["DATA_DIR", "TIERS", "shipped_demo_path", "shipped_oscillator_params", "shipped_demos", "shipped_tiers"]

DATA_DIR = os.path.join(os.path.dirname(os.path.abspath(__file__)), "data")
TIERS = ("sac", "open-loop", "open-loop-half", "planner")
#: The locomotion files were recorded in the v5 MuJoCo envs (and their rllib_moeguide/Sparse*-v5 variants);
#: the maze files in the rllib_moeguide/PointMaze_*-v0 envs.
SHIPPED_VERSION = "v5"
MAZE_VERSION = "v0"


def _env_stem(env_id: str) -> str:
    """File stem of an env id: ``Hopper-v5`` -> ``hopper``, ``rllib_moeguide/PointMaze_UMaze-v0`` ->
    ``pointmaze_umaze``."""
    return env_id.split("/")[-1].rpartition("-")[0].lower()


def _return_mean(path: str) -> float:
    try:
        with open(path + ".json") as handle:
            return float(json.load(handle)["return_mean"])
    except (OSError, ValueError, KeyError, TypeError):  # no readable provenance: never the default
        return float("-inf")


def shipped_demos() -> dict[str, dict[str, str]]:
    """Env stem (e.g. ``"hopper"``) -> {tier: path of its shipped demonstration file}, best tier first.

    Best = the highest mean return in the file's provenance (ties: the order of :data:`TIERS`).
    """
    found: dict[str, dict[str, str]] = {}
    if os.path.isdir(DATA_DIR):
        for name in sorted(os.listdir(DATA_DIR)):
            for tier in TIERS:  # "<stem>_<tier>.npz", the stem may hold "_" itself (pointmaze_umaze)
                suffix = "_" + tier.replace("-", "_") + ".npz"
                if name.endswith(suffix):
                    found.setdefault(name.removesuffix(suffix), {})[tier] = os.path.join(DATA_DIR, name)
    ranked = {}
    for stem, tiers in found.items():
        order = sorted(tiers, key=lambda tier: (-_return_mean(tiers[tier]), TIERS.index(tier)))
        ranked[stem] = {tier: tiers[tier] for tier in order}
    return ranked


def shipped_tiers(env_id: str) -> dict[str, str]:
    """{tier: path} of ``env_id``'s shipped demonstrations, best first (sparse ids: their dense env's); empty if
    none."""
    return shipped_demos().get(_env_stem(env_id).removeprefix("sparse"), {})


def shipped_demo_path(spec: str) -> str:
    """Path of the shipped demonstrations named by ``spec``: ``"<env id>"`` (its best tier) or ``"<env id>@<tier>"``.

    Raises:
        ValueError: no shipped demonstrations for the env, or not of that tier (the message lists what there is).
    """
    env_id, _, tier = spec.partition("@")
    tiers = shipped_tiers(env_id)
    if not tiers:
        raise ValueError(f"no shipped demonstrations for {env_id!r}; available: {sorted(shipped_demos())}")
    version = env_id.rpartition("-")[2]
    expected = MAZE_VERSION if _env_stem(env_id).startswith("pointmaze") else SHIPPED_VERSION
    if version != expected:  # the files hold that version's observations: another version's may differ
        raise ValueError(
            f"shipped demonstrations are of the {expected} envs, not {env_id!r} (use "
            f"'{env_id.rpartition('-')[0]}-{expected}')"
        )
    if not tier:
        return next(iter(tiers.values()))
    if tier not in tiers:
        raise ValueError(
            f"no shipped {tier!r} demonstrations for {env_id!r}; its tiers: {list(tiers)} (known tiers: {list(TIERS)})"
        )
    return tiers[tier]


def shipped_oscillator_params(env_id: str) -> dict:
    """Oscillator parameters found by ``python -m rllib_moeguide.demos search`` for ``env_id``."""
    path = os.path.join(DATA_DIR, "oscillators", f"{_env_stem(env_id)}.json")
    if not os.path.isfile(path):
        raise ValueError(
            f"no shipped oscillator parameters for {env_id!r} (looked for {path}); run `python -m "
            "rllib_moeguide.demos search`"
        )
    with open(path) as handle:
        return json.load(handle)["params"]
