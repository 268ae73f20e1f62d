"""The similarity-model interface: fit on demonstration states, score states by loss.

A similarity model learns the demonstrations' states and returns, for any state, a
loss ``L(s)`` that is small for expert-like states and large elsewhere: the paper's
per-state reconstruction error, the mean squared error over features between the
(standardised) state and its reconstruction. :class:`~rllib_moeguide.rewards.RewardMapping`
turns that loss into the intrinsic reward.

Missing features. Demonstration states may hold NaN where a feature was not observed.
Training imputes such entries with the feature's mean (0 after standardisation) at the
input and leaves them out of the loss, so the model is never asked to reproduce a value
nobody saw. Scoring full observations (the agent's, during RL) is unaffected; scoring
states with NaN (e.g. held-out demonstration states) uses the same masking and averages
the error over the observed features only.

A feature that *no* demonstration state observes (declared with ``fit(...,
unobserved_features=...)``, e.g. demonstrations recorded without velocity sensors) has
nothing to be learnt from: the model leaves it out of the loss of every state it scores,
the agent's included, so a state's loss does not depend on it at all.
"""

from __future__ import annotations

import contextlib
import inspect
import io
import os
import time
import warnings
from collections.abc import Sequence
from typing import Any, ClassVar, Union

import numpy as np
import torch
from torch import nn

from rllib_moeguide.checks import is_int, is_number
from rllib_moeguide.log import get_logger
from rllib_moeguide.similarity.memory import keep_freed_memory
from rllib_moeguide.similarity.normalizer import Normalizer

__all__ = ["SimilarityModel", "FILE_FORMAT"]

logger = get_logger(__name__)

FILE_FORMAT = "rllib_moeguide.similarity/1"

# loss() evaluates at most this many states at once, to bound memory on large inputs.
_SCORE_CHUNK = 65_536
# Below this many input values (states x features) a single thread is faster: the
# per-op cost of waking torch's intra-op threads exceeds the work (measured: a 39 x 2
# fit ran 9 ms/epoch on 2 threads of a busy machine, 1.4 ms on one).
_SMALL_WORK = 20_000


@contextlib.contextmanager
def _threads_for(num_values: int):
    """Run small workloads on one torch thread; leave large ones to torch's default."""
    if num_values >= _SMALL_WORK or torch.get_num_threads() == 1:
        yield
        return
    previous = torch.get_num_threads()
    torch.set_num_threads(1)
    try:
        yield
    finally:
        torch.set_num_threads(previous)


PathLike = Union[str, "os.PathLike[str]"]


def _positive_int(name: str, value: Any, minimum: int = 1) -> int:
    if not is_int(value, minimum=minimum):
        raise ValueError(f"{name} must be an integer >= {minimum}, got {value!r}")
    return int(value)


class SimilarityModel(nn.Module):
    """Base class: input normalisation, NaN masking, full-batch Adam fit, scoring, save/load.

    Subclasses build their networks in ``__init__`` and implement
    :meth:`reset_parameters`, :meth:`reconstruct` and :meth:`hparams`; a model with a
    training objective other than the reconstruction error (the VAE) also overrides
    :meth:`training_loss`.

    Args:
        obs_dim: Number of features ``d`` of a state.
        normalize: Standardise inputs with per-feature mean and std fitted on the
            demonstrations (stored with the model). Thresholds ``l_min``/``l_max`` are
            then in units of standardised squared error.
    """

    #: The name ``.moe_guide(similarity_model=...)`` and sweep files select this class by (None: not selectable by
    #: name; the built-ins: ``"moe"``, ``"ae"``, ``"vae"``). A subclass that sets it is registered when its module
    #: is imported.
    registry_name: ClassVar[str | None] = None
    _registry: ClassVar[dict[str, type[SimilarityModel]]] = {}  # class name -> class (what a saved model names)
    _by_name: ClassVar[dict[str, type[SimilarityModel]]] = {}  # registry_name -> class

    def __init_subclass__(cls, **kwargs: Any) -> None:
        super().__init_subclass__(**kwargs)
        SimilarityModel._registry[cls.__name__] = cls
        name = cls.__dict__.get("registry_name")
        if name is not None:
            if not isinstance(name, str) or not name:
                raise TypeError(f"{cls.__name__}.registry_name must be a non-empty string, got {name!r}")
            other = SimilarityModel._by_name.get(name)
            if other is not None and _origin(other) != _origin(
                cls
            ):  # the same file imported again (another module name) is fine
                raise TypeError(
                    f"similarity model name {name!r} is taken by {other.__module__}.{other.__qualname__}; "
                    f"give {cls.__name__} another registry_name"
                )
            SimilarityModel._by_name[name] = cls

    @classmethod
    def names(cls) -> list[str]:
        """The names ``.moe_guide(similarity_model=...)`` accepts now (the built-ins, and every subclass
        imported that sets
        :attr:`registry_name`)."""
        return list(SimilarityModel._by_name)

    @classmethod
    def named(cls, name: str) -> type[SimilarityModel]:
        """The class registered as ``name``.

        Raises:
            ValueError: no such name (the message lists the registered ones).
        """
        found = SimilarityModel._by_name.get(name) if isinstance(name, str) else None
        if found is None:
            raise ValueError(
                f"no similarity model is registered as {name!r}; registered: {cls.names()} (a model of your own: "
                "subclass SimilarityModel with registry_name = '...', and import its module first -- in a sweep "
                "file, list it under imports:)"
            )
        return found

    @classmethod
    def from_settings(cls, obs_dim: int, **settings: Any) -> SimilarityModel:
        """An unfitted model for ``obs_dim`` features from the ``.moe_guide(...)`` model settings
        (``bottleneck``, ``hidden``,
        ``num_experts``, ``normalize``): those the constructor takes are passed, the others left out (an autoencoder has
        no experts); a constructor with ``**kwargs`` gets them all."""
        parameters = inspect.signature(cls.__init__).parameters
        if any(p.kind is inspect.Parameter.VAR_KEYWORD for p in parameters.values()):
            return cls(obs_dim, **settings)
        return cls(obs_dim, **{key: value for key, value in settings.items() if key in parameters})

    def __init__(self, obs_dim: int, *, normalize: bool = True) -> None:
        super().__init__()
        self.obs_dim = _positive_int("obs_dim", obs_dim)
        if not isinstance(normalize, bool):
            raise ValueError(f"normalize must be True or False, got {normalize!r}")
        self.normalizer = Normalizer(self.obs_dim, enabled=normalize)
        self.fitted = False
        #: Training loss after each epoch of the last :meth:`fit`, ``(epochs,)``.
        self.history: np.ndarray | None = None
        #: What the last :meth:`fit` was run with (epochs, lr, seed, states, seconds).
        self.fit_info: dict[str, Any] = {}

    # ------------------------------------------------------------------ subclass API
    def hparams(self) -> dict[str, Any]:
        """Constructor keyword arguments that rebuild this model (saved in its file)."""
        raise NotImplementedError

    def reset_parameters(self, generator: torch.Generator | None = None) -> None:
        """Re-initialise all weights from ``generator`` (``fit`` calls this with its seed)."""
        raise NotImplementedError

    def reconstruct(self, x: torch.Tensor) -> torch.Tensor:
        """Reconstruction of standardised states: ``(batch, obs_dim) -> (batch, obs_dim)``."""
        raise NotImplementedError

    def training_loss(self, x: torch.Tensor, mask: torch.Tensor | None, generator: torch.Generator) -> torch.Tensor:
        """Scalar objective on standardised states ``x`` (batch, obs_dim).

        ``mask`` (same shape, float 0/1) marks observed entries, ``None`` if all are.
        Default: mean squared reconstruction error over the observed entries.
        """
        return _masked_mse(self.reconstruct(x), x, mask)

    # ------------------------------------------------------------------ fitting
    def fit(
        self,
        states: np.ndarray,
        *,
        epochs: int = 3000,
        lr: float = 1e-3,
        seed: int = 0,
        log_every: int | None = None,
        unobserved_features: Sequence[int] | None = None,
    ) -> SimilarityModel:
        """Fit on demonstration states with full-batch Adam (the paper: lr 1e-3, 3000 epochs).

        Weights are re-initialised from ``seed`` first, so a fit is reproducible and a
        second ``fit`` starts afresh.

        Args:
            states: ``(num_states, obs_dim)`` demonstration states; NaN marks a missing
                feature. Rows with no observed feature are dropped (with a warning).
            epochs: Number of full-batch Adam steps.
            lr: Adam learning rate.
            seed: Seed of the weight initialisation (and of the VAE's sampling noise).
            log_every: Print the training loss every this many epochs (``None``: quiet).
            unobserved_features: Feature indices no demonstration state observes (NaN, or
                blanked here): allowed to be NaN in every state, and left out of the loss of
                every state this model scores (recorded in ``fit_info``, saved with the model).

        Returns:
            ``self``, fitted.

        Raises:
            ValueError: wrong shape or width, inf values, a feature that is NaN in every
                state (and not in ``unobserved_features``), fewer than 2 usable states, bad
                ``epochs``/``lr``/``seed``/``unobserved_features``.
        """
        epochs = _positive_int("epochs", epochs)
        if not is_number(lr, positive=True):
            raise ValueError(f"lr must be a finite number > 0, got {lr!r}")
        if not is_int(seed):
            raise ValueError(f"seed must be an integer, got {seed!r}")
        if log_every is not None:
            log_every = _positive_int("log_every", log_every)
        unobserved = self._check_unobserved(unobserved_features)
        x, observed = self._fit_states(states, unobserved)

        keep_freed_memory()
        start = time.perf_counter()
        self.normalizer.fit(x)
        xt = self.normalizer(torch.from_numpy(x))
        mask = None
        if not observed.all():
            mask_t = torch.from_numpy(observed)
            xt = torch.where(mask_t, xt, torch.zeros(()))
            mask = mask_t.to(xt.dtype)
        history = self._train(xt, mask, epochs=epochs, lr=lr, seed=seed, log_every=log_every)
        self.fitted = True
        self.history = history.numpy()
        self.fit_info = {
            "epochs": epochs,
            "lr": float(lr),
            "seed": int(seed),
            "num_states": int(len(x)),
            "missing_fraction": float(1.0 - observed.mean()),
            "unobserved_features": list(unobserved),
            "final_loss": float(self.history[-1]),
            "seconds": time.perf_counter() - start,
        }
        return self

    def _fit_states(self, states: np.ndarray, unobserved: tuple[int, ...]) -> tuple[np.ndarray, np.ndarray]:
        """The states a fit trains on and their observed-feature mask: checked, unobserved features blanked, rows
        with nothing observed dropped (with a warning)."""
        x = self._check_states(states, "fit()")
        if unobserved:
            x = x.copy()
            x[:, list(unobserved)] = np.nan
        observed = ~np.isnan(x)
        empty_rows = ~observed.any(axis=1)
        if empty_rows.any():
            warnings.warn(
                f"fit(): dropping {int(empty_rows.sum())} of {len(x)} state(s) with no observed feature",
                stacklevel=3,
            )
            x, observed = x[~empty_rows], observed[~empty_rows]
        never = np.setdiff1d(np.flatnonzero(~observed.any(axis=0)), unobserved)
        if never.size:
            raise ValueError(
                f"fit(): feature(s) {never.tolist()} are NaN in every state; a similarity model cannot learn a "
                "feature nobody observed (declare it with unobserved_features=..., or drop it with "
                "load_demos(..., drop_features=...))"
            )
        if len(x) < 2:
            raise ValueError(f"fit() needs at least 2 states with observed features, got {len(x)}")
        return x, observed

    def _train(
        self, xt: torch.Tensor, mask: torch.Tensor | None, *, epochs: int, lr: float, seed: int, log_every: int | None
    ) -> torch.Tensor:
        """Full-batch Adam from weights re-initialised by ``seed``: the training loss of every epoch."""
        generator = torch.Generator().manual_seed(int(seed))
        self.reset_parameters(generator)
        self.train()
        optimizer = torch.optim.Adam(self.parameters(), lr=lr, foreach=True)
        history = torch.empty(epochs)
        with _threads_for(xt.numel()):
            for epoch in range(epochs):
                optimizer.zero_grad(set_to_none=True)
                objective = self.training_loss(xt, mask, generator)
                objective.backward()
                optimizer.step()
                history[epoch] = objective.detach()
                if log_every and ((epoch + 1) % log_every == 0 or epoch + 1 == epochs):
                    logger.info(f"[{type(self).__name__}] epoch {epoch + 1}/{epochs}  loss {history[epoch].item():.6g}")
        self.eval()
        return history

    def _check_unobserved(self, features: Sequence[int] | None) -> tuple[int, ...]:
        if features is None:
            return ()
        if isinstance(features, str) or not all(is_int(i) for i in list(features)):
            raise ValueError(f"unobserved_features must be a list of feature indices, got {features!r}")
        indices = sorted({int(i) for i in features})
        if len(indices) != len(list(features)) or any(not 0 <= i < self.obs_dim for i in indices):
            raise ValueError(
                f"unobserved_features={list(features)} must name distinct features in 0..{self.obs_dim - 1}"
            )
        if len(indices) == self.obs_dim:
            raise ValueError(f"unobserved_features={indices} leaves none of the {self.obs_dim} features observed")
        return tuple(indices)

    @property
    def unobserved_features(self) -> tuple[int, ...]:
        """Features no demonstration state observed (left out of every loss); ``()`` for a model fitted on all
        of them."""
        return tuple(self.fit_info.get("unobserved_features") or ())

    # ------------------------------------------------------------------ scoring
    def loss(self, states: np.ndarray) -> np.ndarray:
        """Per-state loss ``L(s)``: mean squared reconstruction error over features.

        Args:
            states: ``(batch, obs_dim)``. NaN entries are treated as unobserved (the error
                is averaged over the observed features of each state).

        Returns:
            ``(batch,)`` float32 losses.
        """
        return self._errors(states, "loss()", per_feature=False)

    def feature_errors(self, states: np.ndarray) -> np.ndarray:
        """Squared reconstruction error of every feature (in the model's standardised units).

        ``loss(states)`` is the row mean of this over the observed features; which
        features carry a loss tells why states are (dis)similar to the demonstrations.

        Returns:
            ``(batch, obs_dim)`` float32; NaN where a state's feature is unobserved.
        """
        return self._errors(states, "feature_errors()", per_feature=True)

    def _errors(self, states: np.ndarray, where: str, per_feature: bool) -> np.ndarray:
        if not self.fitted:
            raise RuntimeError(f"{type(self).__name__}.{where} called before fit() (or load())")
        x = self._check_states(states, where)
        if self.unobserved_features:  # never learnt: out of every state's loss
            x = x.copy()
            x[:, list(self.unobserved_features)] = np.nan
        nan = np.isnan(x)
        has_nan = bool(nan.any())
        if has_nan and (~nan).sum(axis=1).min() == 0:
            rows = np.flatnonzero(nan.all(axis=1))
            raise ValueError(f"{where}: state(s) {rows[:10].tolist()} have no observed feature")
        out = np.empty(x.shape if per_feature else len(x), dtype=np.float32)
        with torch.inference_mode(), _threads_for(x.size):
            for lo in range(0, len(x), _SCORE_CHUNK):
                xt = self.normalizer(torch.from_numpy(x[lo : lo + _SCORE_CHUNK]))
                if has_nan:
                    mask = torch.from_numpy(~nan[lo : lo + _SCORE_CHUNK])
                    xt = torch.where(mask, xt, torch.zeros(()))
                    err = (self.reconstruct(xt) - xt).square_().mul_(mask)
                    result = (
                        torch.where(mask, err, torch.tensor(float("nan")))
                        if per_feature
                        else err.sum(dim=1) / mask.sum(dim=1)
                    )
                else:
                    err = (self.reconstruct(xt) - xt).square_()
                    result = err if per_feature else err.mean(dim=1)
                out[lo : lo + len(result)] = result.numpy()
        return out

    def _check_states(self, states: np.ndarray, where: str) -> np.ndarray:
        try:
            x = np.asarray(states, dtype=np.float32)
        except (TypeError, ValueError) as err:
            raise ValueError(f"{where}: states must be numeric, got {type(states).__name__} ({err})") from None
        except OverflowError as err:
            raise ValueError(f"{where}: states overflow float32 ({err}); rescale them") from None
        if x.ndim != 2:
            raise ValueError(
                f"{where}: states must have shape (batch, obs_dim={self.obs_dim}), got shape {x.shape}"
                + (" (use states[None] for a single state)" if x.ndim == 1 else "")
            )
        if x.shape[1] != self.obs_dim:
            raise ValueError(
                f"{where}: states have {x.shape[1]} features, the model was built for obs_dim={self.obs_dim}"
            )
        if np.isinf(x).any():
            rows, cols = np.nonzero(np.isinf(x))
            original = np.asarray(states)[rows[0], cols[0]]
            if np.isfinite(original):
                raise ValueError(
                    f"{where}: state {rows[0]}, feature {cols[0]} is {float(original):.3g}, which overflows float32 "
                    f"(largest {float(np.finfo(np.float32).max):.3g}); rescale that feature"
                )
            raise ValueError(
                f"{where}: states contain inf (e.g. state {rows[0]}, feature {cols[0]}); only finite values or "
                "NaN (missing) are allowed"
            )
        return np.ascontiguousarray(x)

    # ------------------------------------------------------------------ persistence
    def save(self, path: PathLike) -> None:
        """Write weights, normaliser, hyperparameters and fit info to ``path`` (torch file)."""
        data = self.to_bytes()
        parent = os.path.dirname(os.fspath(path))
        if parent:
            os.makedirs(parent, exist_ok=True)
        tmp = f"{os.fspath(path)}.tmp{os.getpid()}"
        with open(tmp, "wb") as handle:
            handle.write(data)
        os.replace(tmp, path)  # atomic: a reader never sees a half-written model

    def to_bytes(self) -> bytes:
        """The content of a :meth:`save` file, e.g. to embed the model in a checkpoint."""
        if not self.fitted:
            raise RuntimeError(f"{type(self).__name__}.save() called before fit(): nothing to save")
        payload = {
            "format": FILE_FORMAT,
            "class": type(self).__name__,
            "hparams": self.hparams(),
            "state_dict": self.state_dict(),
            "history": None if self.history is None else torch.from_numpy(self.history),
            "fit_info": dict(self.fit_info),
        }
        buffer = io.BytesIO()
        torch.save(payload, buffer)
        return buffer.getvalue()

    @classmethod
    def load(cls, path: PathLike) -> SimilarityModel:
        """Rebuild a model written by :meth:`save`; its losses are bit-identical.

        ``SimilarityModel.load`` returns whichever class the file holds; a subclass's
        ``load`` (e.g. ``Autoencoder.load``) also checks that the file holds that class.
        """
        path = os.fspath(path)
        if not os.path.isfile(path):
            raise FileNotFoundError(f"similarity model file {path!r} does not exist")
        with open(path, "rb") as handle:
            return cls.from_bytes(handle.read(), source=repr(path))

    @classmethod
    def from_bytes(cls, data: bytes, source: str = "similarity model bytes") -> SimilarityModel:
        """Inverse of :meth:`to_bytes` (``source`` names the origin in error messages)."""
        try:
            payload = torch.load(io.BytesIO(data), map_location="cpu", weights_only=True)
        except Exception as err:  # torch raises many types for truncated/foreign files
            raise ValueError(
                f"{source} is not a readable similarity model file ({type(err).__name__}: {err})"
            ) from None
        if not isinstance(payload, dict) or payload.get("format") != FILE_FORMAT:
            found = payload.get("format") if isinstance(payload, dict) else type(payload).__name__
            raise ValueError(f"{source} is not a similarity model file of format {FILE_FORMAT!r} (found {found!r})")
        name = payload["class"]
        model_cls = SimilarityModel._registry.get(name)
        if model_cls is None:
            raise ValueError(
                f"{source} holds an unknown model class {name!r}; known: {sorted(SimilarityModel._registry)}"
            )
        if not issubclass(model_cls, cls):
            raise ValueError(f"{source} holds a {name}, not a {cls.__name__}")
        model = model_cls(**payload["hparams"])
        model.load_state_dict(payload["state_dict"])
        model.eval()
        model.fitted = True
        history = payload.get("history")
        model.history = None if history is None else history.numpy()
        model.fit_info = dict(payload.get("fit_info") or {})
        return model

    def extra_repr(self) -> str:
        return ", ".join(f"{k}={v!r}" for k, v in self.hparams().items())


def _origin(cls: type) -> tuple:
    """Where a class is defined: its source file (or module, when it has none) and qualified name."""
    try:
        where = os.path.realpath(inspect.getfile(cls))
    except (TypeError, OSError):
        where = cls.__module__
    return where, cls.__qualname__


def _masked_mse(xhat: torch.Tensor, x: torch.Tensor, mask: torch.Tensor | None) -> torch.Tensor:
    err = (xhat - x).square()
    if mask is None:
        return err.mean()
    return (err * mask).sum() / mask.sum()
