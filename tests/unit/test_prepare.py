"""Where the sweep's driver (and bench/guidance.py) caches fitted similarity models."""

import os

from rllib_moeguide.tune.prepare import model_cache_dir


def test_local_output_keeps_the_cache_beside_the_sweep(tmp_path):
    assert model_cache_dir(str(tmp_path / "out")) == str(tmp_path / "out" / "model_cache")


def test_uri_output_or_none_uses_the_user_cache(tmp_path, monkeypatch):
    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path / "xdg"))
    expected = str(tmp_path / "xdg" / "rllib_moeguide" / "model_cache")
    assert model_cache_dir("s3://bucket/sweeps") == expected
    assert model_cache_dir("file:///tmp/sweeps") == expected
    assert model_cache_dir() == expected


def test_without_xdg_cache_home_the_cache_is_under_home(monkeypatch):
    monkeypatch.delenv("XDG_CACHE_HOME", raising=False)
    assert model_cache_dir() == os.path.join(os.path.expanduser("~/.cache"), "rllib_moeguide", "model_cache")
