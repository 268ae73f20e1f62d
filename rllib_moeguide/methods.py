"""The paper's methods, each declared once: what it adds to the env reward, what it needs, where it runs.

Pure Python (no Ray, no torch). ``.moe_guide(method=NAME)`` looks a method up here; the section's
validation, the guided replay buffers, the on-policy guidance and its learner connector, the DQN and
PPO configs and the Tune CLI all read these declarations -- none of them lists method names of its
own -- and every one of them composes the reward with :meth:`Method.compose`::

    r = (r_env if keeps_env_reward else 0) + beta_t * r_int

``r_int`` is the method's intrinsic reward (:attr:`Method.intrinsic`: R_sim of the similarity model,
or an online RND / ICM module's reward; ER-type methods have none), ``beta_t = beta0 * decay**t``
per env step (``beta0`` throughout for a method that does not decay, ``ir``).

A method of your own is one :class:`Method` passed to :func:`register_method`, e.g. the paper's
MoE-GUIDE at half the weight of the env reward::

    >>> from rllib_moeguide.methods import Method, get_method, register_method
    >>> half = register_method(Method("moe_guide_half_env", "0.5 r_env + beta_t R_sim", intrinsic="similarity",
    ...                               env_weight=0.5, pretrains_by_default=True))
    >>> half.compose(2.0, 1.0, 0.5)
    1.5
    >>> get_method("moe_guide").compose(2.0, 1.0, 0.5)
    2.5
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

__all__ = [
    "Method",
    "METHODS",
    "DEFAULT_METHOD",
    "INTRINSIC_SOURCES",
    "ALGORITHMS",
    "get_method",
    "register_method",
    "method_names",
]

#: ``.moe_guide(method=...)``'s default: the paper's method.
DEFAULT_METHOD = "moe_guide"

#: Where a method's intrinsic reward comes from: the fitted similarity model (R_sim), or an online module.
INTRINSIC_SOURCES = ("similarity", "rnd", "icm")
#: The algorithm families the plugin guides.
ALGORITHMS = ("sac", "dqn", "ppo")


@dataclass(frozen=True)
class Method:
    """One method of ``.moe_guide(method=...)``.

    Attributes:
        name: What ``method=`` takes.
        summary: One line of what it trains on (the section's help).
        intrinsic: The source of ``r_int`` (:data:`INTRINSIC_SOURCES`), or None: the env reward alone (an ER method;
            a similarity model given to it only logs R_sim).
        env_weight: The weight of the env reward in the composition (0: the intrinsic reward alone, ``ir``).
        decays: Whether beta follows ``beta0 * decay**t`` (False: ``beta0`` throughout).
        pretrains_by_default: Whether ``pretrain_steps="auto"`` pretrains it (episodes start from demonstration states).
        must_pretrain: Whether the method *is* its pretraining (``er_pretrain``, ``ir_pretrain``): 0 steps is refused.
        default_beta0: ``beta0`` when not given.
        algorithms: The algorithm families that support it (:data:`ALGORITHMS`).
    """

    name: str
    summary: str
    intrinsic: str | None = None
    env_weight: float = 1.0
    decays: bool = True
    pretrains_by_default: bool = False
    must_pretrain: bool = False
    default_beta0: float = 1.0
    algorithms: tuple[str, ...] = ALGORITHMS

    def __post_init__(self) -> None:
        if not isinstance(self.name, str) or not self.name:
            raise ValueError(f"Method.name must be a non-empty string, got {self.name!r}")
        if self.intrinsic is not None and self.intrinsic not in INTRINSIC_SOURCES:
            raise ValueError(
                f"Method {self.name!r}: intrinsic must be None or one of {list(INTRINSIC_SOURCES)}, got "
                f"{self.intrinsic!r}"
            )
        unknown = [a for a in self.algorithms if a not in ALGORITHMS]
        if unknown or not self.algorithms:
            raise ValueError(
                f"Method {self.name!r}: algorithms must be a non-empty subset of {list(ALGORITHMS)}, got "
                f"{list(self.algorithms)}"
            )
        if self.intrinsic in ("rnd", "icm") and "ppo" in self.algorithms:
            raise ValueError(f"Method {self.name!r}: RND/ICM modules train on replayed batches; PPO cannot run them")
        if not self.decays and self.intrinsic is None:
            raise ValueError(
                f"Method {self.name!r}: decays=False is about the intrinsic reward's weight; this method pays none"
            )

    @property
    def uses_similarity(self) -> bool:
        """It needs a similarity model (R_sim is its intrinsic reward)."""
        return self.intrinsic == "similarity"

    @property
    def pays_intrinsic(self) -> bool:
        return self.intrinsic is not None

    @property
    def keeps_env_reward(self) -> bool:
        return self.env_weight != 0

    def beta(self, schedule: Any, env_steps: Any) -> Any:
        """beta at ``env_steps`` (a number or an array) under ``schedule``
        (:class:`~rllib_moeguide.rewards.BetaSchedule`)."""
        return schedule(env_steps) if self.decays else schedule.beta0

    def compose(self, r_env: Any, r_int: Any, beta: Any) -> Any:
        """The reward a learner trains on: ``env_weight * r_env + beta * r_int`` (numbers, numpy arrays or
        tensors alike).

        A weight of 1 leaves ``r_env`` as it is and 0 drops it, so the arithmetic is exactly ``r_env + beta * r_int``
        and ``beta * r_int`` for the paper's methods; an ER method (no intrinsic reward) returns ``r_env``.
        """
        if not self.pays_intrinsic:
            return r_env
        weighted = r_env if self.env_weight == 1 else 0.0 if self.env_weight == 0 else self.env_weight * r_env
        return weighted + beta * r_int


#: Every method ``.moe_guide(method=...)`` takes, by name, in the order they were declared.
METHODS: dict[str, Method] = {}


def register_method(method: Method) -> Method:
    """Add ``method`` (a name already taken by another declaration is refused); returns it."""
    if not isinstance(method, Method):
        raise TypeError(f"register_method() takes a Method, got {type(method).__name__}")
    if METHODS.get(method.name, method) != method:
        raise ValueError(
            f"a method named {method.name!r} is registered already, declared otherwise: {METHODS[method.name]}"
        )
    METHODS[method.name] = method
    return method


def get_method(name: str) -> Method:
    """The method named ``name``.

    Raises:
        ValueError: no such method (the message lists them).
    """
    method = METHODS.get(name) if isinstance(name, str) else None
    if method is None:
        raise ValueError(f"unknown method {name!r}; the methods: {method_names()}")
    return method


def method_names(algorithm: str | None = None) -> list[str]:
    """The registered methods' names (only those ``algorithm`` supports, when given)."""
    return [name for name, method in METHODS.items() if algorithm is None or algorithm in method.algorithms]


for _method in (
    Method("er", "plain SAC: the env reward alone (ER-only)"),
    Method("moe_guide", "r_env + beta_t R_sim (MoE-GUIDE)", intrinsic="similarity", pretrains_by_default=True),
    Method("ir", "beta0 R_sim alone, no decay (IR)", intrinsic="similarity", env_weight=0.0, decays=False),
    # RND/ICM rewards are std-normalised (~1 per step); the paper sizes their bonus at ~1 % of MuJoCo's reward.
    Method(
        "er_rnd",
        "r_env + beta_t x an online RND bonus (ER+RND)",
        intrinsic="rnd",
        default_beta0=0.01,
        algorithms=("sac",),
    ),
    Method(
        "er_icm",
        "r_env + beta_t x an online ICM bonus (ER+ICM)",
        intrinsic="icm",
        default_beta0=0.01,
        algorithms=("sac",),
    ),
    # Pretraining resets a MuJoCo simulator to demonstration states: not for DQN's discrete worlds.
    Method(
        "er_pretrain",
        "er after pretrain_steps of pretraining (ER+pretraining)",
        pretrains_by_default=True,
        must_pretrain=True,
        algorithms=("sac", "ppo"),
    ),
    Method(
        "ir_pretrain",
        "ir after pretrain_steps of pretraining (IR+pretraining)",
        intrinsic="similarity",
        env_weight=0.0,
        decays=False,
        pretrains_by_default=True,
        must_pretrain=True,
        algorithms=("sac", "ppo"),
    ),
):
    register_method(_method)
del _method
