"""Runs written by the package's first layout restore with today's code (tests/data/legacy, made by
ci/make_legacy_fixture.py).

The fixture's pickles name the old module paths (``rllib_moeguide.algorithm.MoEGuide``,
``rllib_moeguide.catalog.PaperSACCatalog``, ``rllib_moeguide.envs.metrics...``); the sweep
that resumes from an old Tune experiment directory is in tests/cli/test_tune_cli.py.
"""

import importlib
import json
import os
import pickle
import shutil

import numpy as np
import pytest

from rllib_moeguide._compat import OLD_MODULES

pytestmark = pytest.mark.rllib

LEGACY = os.path.join(os.path.dirname(os.path.dirname(os.path.abspath(__file__))), "data", "legacy")


@pytest.mark.parametrize("old, new", sorted(OLD_MODULES.items()))
def test_every_old_module_name_forwards_to_the_same_objects(old, new):
    old_module, new_module = importlib.import_module(old), importlib.import_module(new)
    names = getattr(new_module, "__all__", None) or [n for n in vars(new_module) if not n.startswith("_")]
    assert names, f"{new} exports nothing"
    for name in names:
        assert getattr(old_module, name) is getattr(new_module, name), f"{old}.{name}"
    with pytest.raises(AttributeError):
        old_module.no_such_name


def test_old_pickled_names_load_the_new_classes():
    from rllib_moeguide.rllib.callbacks import log_sparse_episode_metrics
    from rllib_moeguide.rllib.fast.catalog import PaperSACCatalog
    from rllib_moeguide.rllib.sac import MoEGuide
    from rllib_moeguide.tune.trial import MoEGuideTrial

    # What the first layout's pickles hold: a global by (module, qualified name).
    for module, name, obj in [
        ("rllib_moeguide.algorithm", "MoEGuide", MoEGuide),
        ("rllib_moeguide.catalog", "PaperSACCatalog", PaperSACCatalog),
        ("rllib_moeguide.envs.metrics", "log_sparse_episode_metrics", log_sparse_episode_metrics),
        ("rllib_moeguide.tune_trial", "MoEGuideTrial", MoEGuideTrial),
    ]:
        data = b"\x80\x04c" + module.encode() + b"\n" + name.encode() + b"\n."  # protocol-4 GLOBAL opcode
        assert pickle.loads(data) is obj


def test_a_checkpoint_of_the_first_layout_restores_and_trains_on(ray_session, tmp_path):
    from ray.rllib.algorithms.algorithm import Algorithm

    from rllib_moeguide.rllib.sac import MoEGuide

    facts = json.load(open(os.path.join(LEGACY, "checkpoint.json")))
    assert facts["class"] == "rllib_moeguide.algorithm.MoEGuide"  # what the fixture was written with
    checkpoint = tmp_path / "checkpoint"
    shutil.copytree(os.path.join(LEGACY, "checkpoint"), checkpoint)
    algo = Algorithm.from_checkpoint(str(checkpoint))
    try:
        assert type(algo) is MoEGuide
        buffer = algo.guidance
        assert buffer.env_steps == facts["env_steps"] and buffer.num_r_sim_computed == facts["num_r_sim_computed"]
        assert buffer.current_beta() == pytest.approx(facts["beta"])
        assert len(buffer) == facts["buffer_size"]  # the checkpoint stored its buffer
        assert algo.similarity is not None and algo.similarity.obs_dim == 8  # the model came with it: no demos, no fit
        result = algo.train()
        assert result["moe_guide"]["env_steps"] > facts["env_steps"]
        assert result["moe_guide"]["beta"] < facts["beta"]
        assert np.isfinite(result["learners"]["default_policy"]["qf_loss"])
    finally:
        algo.stop()
