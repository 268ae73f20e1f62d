"""On-disk cache of fitted similarity models, keyed by content hash, safe under concurrency.

The key hashes the demonstration states actually used (after gap / num_demos /
drop_features), the model class and hyperparameters, and the fit settings (epochs, lr,
seed). Trials that differ only in RL settings (seed of SAC, decay, method, thresholds)
get the same key and share one fit. A per-key file lock makes concurrent trials wait
for the first fit instead of repeating it; the model file is written atomically.
"""

from __future__ import annotations

import fcntl
import hashlib
import json
import os
from typing import Callable

from rllib_moeguide.similarity import SimilarityModel

__all__ = ["cached_fit", "cache_key"]


def cache_key(demos, model: SimilarityModel, settings: dict) -> str:
    digest = hashlib.sha256()
    digest.update(demos.states.tobytes())
    digest.update(demos.episode_lengths.tobytes())
    digest.update(json.dumps({"class": type(model).__name__, "hparams": model.hparams(), "fit": settings}, sort_keys=True).encode())
    return digest.hexdigest()[:24]


def cached_fit(cache_dir: str, demos, make_model: Callable[[int], SimilarityModel], settings: dict) -> SimilarityModel:
    """Load the model for this (demos, model, settings) from ``cache_dir``, fitting it once if absent."""
    from rllib_moeguide.settings import fit_similarity_model  # its home; algorithm only re-exports it

    os.makedirs(cache_dir, exist_ok=True)
    model = make_model(demos.obs_dim)
    key = cache_key(demos, model, settings)
    path = os.path.join(cache_dir, f"{type(model).__name__}-{key}.pt")
    with open(path + ".lock", "w") as lock:
        fcntl.flock(lock, fcntl.LOCK_EX)  # released when the file closes
        if os.path.isfile(path):
            print(f"MoE-GUIDE: using cached similarity model {path}", flush=True)
            return SimilarityModel.load(path)
        fit_similarity_model(model, demos, **settings)
        model.save(path)
        return model
