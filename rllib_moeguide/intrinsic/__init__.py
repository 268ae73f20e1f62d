"""Intrinsic rewards: MoE-GUIDE's R_sim, its region-specific decay, and the RND / ICM baselines. Pure
torch/numpy, no Ray."""

from rllib_moeguide.intrinsic.icm import ICM
from rllib_moeguide.intrinsic.novelty import NOVELTY_MODES, RecentVisits, RegionCounts
from rllib_moeguide.intrinsic.online import OnlineIntrinsicReward
from rllib_moeguide.intrinsic.rnd import RND
from rllib_moeguide.intrinsic.running_stats import RunningMeanStd
from rllib_moeguide.intrinsic.similarity import SimilarityReward

__all__ = [
    "SimilarityReward",
    "OnlineIntrinsicReward",
    "RND",
    "ICM",
    "RunningMeanStd",
    "RegionCounts",
    "RecentVisits",
    "NOVELTY_MODES",
]
