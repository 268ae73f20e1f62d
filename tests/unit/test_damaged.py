"""A trial's newest usable checkpoint (rllib_moeguide.rllib.damaged): a damaged newer one is skipped, named."""

from __future__ import annotations

import logging
import pickle

import pytest

from rllib_moeguide.rllib.damaged import DamagedCheckpointError, newest_usable_checkpoint
from rllib_moeguide.tools.render import RenderError, _last_checkpoint


def _checkpoint(trial, number: int, damaged: bool = False):
    path = trial / f"checkpoint_{number:06d}"
    (path / "learner_group" / "learner").mkdir(parents=True)
    (path / "algorithm_state.pkl").write_bytes(pickle.dumps({"step": number}))
    payload = pickle.dumps({"weights": list(range(100))})
    (path / "learner_group" / "learner" / "module_state.pkl").write_bytes(payload[:20] if damaged else payload)
    (path / "rllib_checkpoint.json").write_text('{"type": "Algorithm"}')
    return path


def test_the_newest_checkpoint_when_it_reads_back(tmp_path):
    for number in (9, 10, 2):  # numeric order, not the order of creation or of the names' text
        _checkpoint(tmp_path, number)
    assert newest_usable_checkpoint(str(tmp_path)) == str(tmp_path / "checkpoint_000010")


def test_a_damaged_newest_checkpoint_is_skipped_with_a_warning_naming_its_file(tmp_path, caplog):
    _checkpoint(tmp_path, 1)
    _checkpoint(tmp_path, 2, damaged=True)
    with caplog.at_level(logging.WARNING, logger="rllib_moeguide"):
        assert newest_usable_checkpoint(str(tmp_path)) == str(tmp_path / "checkpoint_000001")
    assert "using checkpoint_000001 instead" in caplog.text
    assert "checkpoint_000002/learner_group/learner/module_state.pkl is damaged or truncated" in caplog.text
    assert _last_checkpoint(str(tmp_path)) == str(tmp_path / "checkpoint_000001")  # what render loads


def test_every_checkpoint_damaged_names_each_bad_file(tmp_path):
    _checkpoint(tmp_path, 1, damaged=True)
    _checkpoint(tmp_path, 2, damaged=True)
    with pytest.raises(DamagedCheckpointError, match=r"every checkpoint is damaged: checkpoint_000002/.*module_state"):
        newest_usable_checkpoint(str(tmp_path))
    with pytest.raises(RenderError, match=r"checkpoint_000001/learner_group/learner/module_state.pkl"):
        _last_checkpoint(str(tmp_path))


def test_no_checkpoint_is_none_and_render_says_nothing_trained(tmp_path):
    assert newest_usable_checkpoint(str(tmp_path)) is None
    with pytest.raises(RenderError, match="a trial directory without checkpoints"):
        _last_checkpoint(str(tmp_path))
