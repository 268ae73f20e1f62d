"""The fields of the ``.moe_guide(...)`` section: each one's default and one line of help (:data:`FIELDS`, in the
builder's order, names from the paper) -- the single source of the builder's docstring, of the sweep files' keys and
of the defaults :class:`~rllib_moeguide.rllib.section.MoEGuideSection` starts from -- and the names the fields take.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

from rllib_moeguide.intrinsic.novelty import DEFAULT_NOVELTY_WINDOW
from rllib_moeguide.methods import DEFAULT_METHOD, get_method, method_names
from rllib_moeguide.rewards import MAPPING_KINDS

__all__ = ["FIELDS", "Field", "METHODS", "SIMILARITY_MODELS", "SAC_NETWORKS", "AUTO", "PAPER_ENV_STEPS", "PAPER_DECAY"]

#: The built-in similarity models by name; ``similarity_model`` takes any name registered with
#: :attr:`rllib_moeguide.similarity.SimilarityModel.registry_name` (``SimilarityModel.names()``).
SIMILARITY_MODELS = ("moe", "ae", "vae")
#: Value of l_min / l_max that asks for thresholds suggested from the data (rllib_moeguide.calibration).
AUTO = "auto"
SAC_NETWORKS = ("paper", "rllib")
#: The methods ``.moe_guide(method=...)`` takes, each declared once in :mod:`rllib_moeguide.methods`; ``*_pretrain``
#: reset episodes to demonstration states for the first ``pretrain_steps`` env steps, then reward like ``er`` / ``ir``;
#: the others pretrain too when ``pretrain_steps > 0``.
METHODS = tuple(method_names())
#: The paper's run length and decay: ``decay="auto"`` ends any planned length at the paper's beta_T / beta0.
PAPER_ENV_STEPS = 1_000_000
PAPER_DECAY = 0.999999


@dataclass(frozen=True)
class Field:
    """One setting of the section: its default and a line of help."""

    default: Any
    help: str


#: Every field of ``.moe_guide(...)``, in the builder's order (names from the paper).
FIELDS: dict[str, Field] = {
    "method": Field(
        DEFAULT_METHOD,
        "what is added to the env reward (rllib_moeguide.methods): "
        + "; ".join(f"{name}: {get_method(name).summary}" for name in METHODS)
        + ". One key, so a Tune grid can sweep methods.",
    ),
    # Similarity model: fitted on `demos` (or loaded from `similarity_model_path`).
    "demos": Field(
        None,
        "demonstrations to fit the similarity model on: a .npz/.csv/.parquet file, 'shipped:<env id>[@<tier>]' "
        "(the package's own; tiers sac, open-loop) or 'minari:<dataset id>' (local); see load_demos",
    ),
    "gap": Field(1, "keep every gap-th demonstration state (paper: 5, i.e. G = 4 states skipped)"),
    "num_demos": Field(None, "use the first num_demos episodes (paper: l); None = all"),
    "drop_features": Field(None, "feature indices to remove from the demonstrations"),
    "unobserved_features": Field(
        None,
        "features the demonstrations were recorded without (names from "
        "rllib_moeguide.envs.observation_names, e.g. 'vx', or indices): NaN in every demo state, "
        "left out of the loss of every scored state (the agent's too); pretraining writes the "
        "env's own reset value for them",
    ),
    "unobserved_fraction": Field(
        0.0,
        "in [0, 1): each other feature is also missing from this share of the demonstration "
        "states (drawn per feature, seeded by similarity_seed); 0 = off",
    ),
    "similarity_model_path": Field(None, "a saved SimilarityModel to load instead of fitting"),
    "similarity_model": Field(
        "moe",
        f"{list(SIMILARITY_MODELS)}: mixture of autoencoders, one autoencoder, a VAE -- or the "
        "registry_name of a SimilarityModel subclass of your own (import its module first; in a "
        "sweep file, list it under imports:)",
    ),
    "num_experts": Field(
        2,
        f"autoencoder experts of the mixture (paper: 1-4), or {AUTO!r}: the fewest within 10 % of the best loss on "
        "the demonstration states the gap held out (rllib_moeguide.similarity.sizing; costs a fit per candidate)",
    ),
    "bottleneck": Field(
        4, f"code width of each expert (paper: 3-10), or {AUTO!r}: the narrowest within 10 % of the best held-out loss"
    ),
    "hidden": Field([32], "hidden layer widths of each encoder (the decoder mirrors them)"),
    "frame_stack": Field(
        False,
        "score each state with its change over frame_offset env steps, (s_t, s_t - s_{t-k}) (the paper's appendix "
        "remedy for demonstrations without velocities: a pose held still or run backwards is no longer paid as the "
        "gait); the demonstrations pair each kept state with the frame k steps before it in its episode, the agent "
        "with its own state k steps back (its first state while t < k). False: plain states (the paper's method); "
        "stack only demonstrations without velocities (with them, HalfCheetah's stacked band lost a fifth of the "
        "return)",
    ),
    "frame_offset": Field(
        1,
        "k of frame_stack, in env steps, independent of the gap (1: consecutive frames; a file recorded every g-th "
        "step allows multiples of g)",
    ),
    "normalize_states": Field(True, "standardise states with the demonstrations' mean/std before the loss"),
    "similarity_epochs": Field(3000, "full-batch Adam epochs of the fit (paper: 3000)"),
    "similarity_lr": Field(1e-3, "Adam learning rate of the fit (paper: 1e-3)"),
    "similarity_seed": Field(0, "seed of the fit (and of 'auto' thresholds' random episodes)"),
    # Mapping g(L).
    "l_min": Field(
        None,
        f"loss at or below which R_sim = scale: a number (paper Table 8) or {AUTO!r}; None (default): {AUTO!r} for "
        "the methods that pay R_sim (moe_guide, ir, ir_pretrain), none for the others (no R_sim logged)",
    ),
    "l_max": Field(
        None,
        f"loss at or above which R_sim = 0; > l_min (a number, {AUTO!r}: the calibration rule, "
        "see rllib_moeguide.calibration, applied when the algorithm is built, or None as for l_min)",
    ),
    "auto_min_quantile": Field(0.95, "'auto' l_min = this quantile of the losses of the demo states the gap skipped"),
    "auto_max_quantile": Field(0.5, "'auto' l_max = this quantile of the losses of random-policy states"),
    "calibration_episodes": Field(10, "random-policy episodes in the env for 'auto' thresholds"),
    "steepness": Field(
        5.0,
        "s in f(x) = exp(-s x) (paper: 20-200 with its hand-set thresholds; 5 with thresholds from the data, "
        "bench/RESULTS.md repro_swimmer)",
    ),
    "scale": Field(1.0, "kappa: R_sim of an expert-like state (paper: 0.01-5)"),
    "mapping": Field("exponential", f"f of g(L): {list(MAPPING_KINDS)} (paper: exponential)"),
    # Schedule beta_t.
    "beta0": Field(
        None, "weight of the intrinsic reward at t = 0; None: 1.0, or 0.01 for er_rnd/er_icm (~1 % of MuJoCo's reward)"
    ),
    "decay": Field(
        AUTO,
        f"lambda in (0, 1]: beta_t = beta0 * decay**t per env step (paper: 0.999995-0.999999); ir does not decay. "
        f"{AUTO!r} (default): the decay that ends planned_env_steps at the paper's beta_T = beta0 * 0.999999**1e6 "
        "(0.368 beta0), i.e. 0.999999**(1e6 / planned_env_steps)",
    ),
    "planned_env_steps": Field(
        None,
        f"the run's length in env steps, which {AUTO!r} decay and pretrain_steps are sized to; None: the "
        "paper's 1,000,000. A sweep sets it to its stop_env_steps (scaled by --budget)",
    ),
    # RND / ICM baselines.
    "intrinsic_feature_dim": Field(128, "RND/ICM feature width (paper: 128)"),
    "intrinsic_hidden": Field(256, "RND/ICM hidden width (paper: 256)"),
    "intrinsic_lr": Field(3e-4, "RND/ICM Adam learning rate (paper: 3e-4)"),
    # Region-specific decay of R_sim (the paper's appendix remedy for agents that stay in rewarded states).
    "novelty": Field(
        AUTO,
        "None, 'episodic', 'lifetime' or 'recent': multiply R_sim by n**-novelty_power, n = visits of the state's "
        "region (SimHash of the standardised state) in this episode / over the run / in the episode's last "
        "novelty_window steps; unvisited regions keep full reward. 'auto' (default): 'recent' when l_min or "
        "l_max is 'auto' (calibrated thresholds reward held poses; bench/RESULTS.md, repro_swimmer), "
        "else None (the paper's method)",
    ),
    "novelty_bits": Field(16, "SimHash bits of a region (at most 2**bits regions); 1-62"),
    "novelty_power": Field(0.5, "decay exponent: a region's n-th visit pays n**-power of R_sim (0.5: 1/sqrt(n))"),
    "novelty_window": Field(
        DEFAULT_NOVELTY_WINDOW,
        "novelty='recent' only: env steps of the episode's sliding window of visit counts; shorter than a "
        "gait's period, so a gait keeps its R_sim and a pose does not (bench/novelty.py)",
    ),
    "pretrain_steps": Field(
        AUTO,
        "env steps (over all env copies) during which episodes start from random demonstration states "
        "(joint angles and velocities written into the simulator); needs demos; 0 = off. "
        f"{AUTO!r} (default): pretrain_fraction x planned_env_steps for moe_guide, er_pretrain and "
        "ir_pretrain when demos are given and the env can be reset to them (a MuJoCo env), else 0",
    ),
    "pretrain_fraction": Field(
        0.1,
        f"pretrain_steps={AUTO!r}: the share of planned_env_steps spent pretraining, in [0, 1] "
        "(0.1: the 10k of 100k that won on Swimmer, bench/RESULTS.md repro_swimmer)",
    ),
    "similarity_cache_dir": Field(
        None,
        "cache fitted similarity models here, keyed by a hash of the demonstrations' content and every "
        "fit setting: trials that differ only in seed, decay, method, ... share one fit",
    ),
    "sac_networks": Field(
        "paper",
        f"SAC only, {list(SAC_NETWORKS)}: 2x256 ReLU with the critic on concat(obs, action), or "
        "RLlib 2.61's default multi-stream critic",
    ),
}
_LIST_FIELDS = ("hidden", "drop_features", "unobserved_features")
