"""MoE-GUIDE for on-policy RLlib algorithms (PPO): R_sim scored on the driver, the bonus added before GAE.

* :mod:`.guidance` -- :class:`EpisodeGuidance`: scores every sampled transition once, on the driver, and
  attaches beta_t * R_sim to its episode chunk as a column (the replay buffers' logic, without a buffer);
* :mod:`.connector` -- :class:`AddGuidanceBonus`: the learner connector piece, placed before RLlib's GAE,
  that adds the column to the rewards advantages are computed from;
* :mod:`.learner` -- :class:`MoEGuidePPOTorchLearner`: RLlib's PPO torch learner with that piece in place.

The config and algorithm are :mod:`rllib_moeguide.rllib.ppo` (``MoEGuidePPOConfig`` / ``MoEGuidePPO``).
"""
