# Reduced-budget reproduction (fast-path issue), sparse env: SparseWalker2d-v5, ER-only vs MoE-GUIDE, 3 seeds,
# 100k env steps per trial (the paper: 1M steps, 5 seeds; Table 9 settings below). Written by hand.
# MoE-GUIDE: Table 9's SparseWalker2d row (3 experts, bottleneck 7, Lmin 0.04, Lmax 0.5, s 100, scale 0.01)
# with the paper's pretraining (50k env steps from demonstration states, our choice of length -- the paper
# does not give it), and the same model and scale with calibrated thresholds (`auto`, s 5), no pretraining.
# Normalisation: states standardised with the demo states' mean/std before the loss (normalize_states: true).
# Demonstrations: the shipped open-loop Walker2d expert (10 episodes, return ~639), every 5th state.
# SAC: the paper's, buffer 1M, RLlib's default learning start and prioritized replay, fast replay path.
name: repro_sparse
description: SparseWalker2d-v5, ER-only vs MoE-GUIDE (paper settings + pretraining, calibrated), 3 seeds, 100k steps
stop_env_steps: 100000
seeds: [0, 1, 2]
checkpoint_every: 25
max_failures: 1
max_concurrent: 9
base:
  environment: {env: rllib_moeguide/SparseWalker2d-v5}
  env_runners: {num_env_runners: 0}
  resources: {num_cpus_for_main_process: 0.2}
  learners: {num_cpus_per_learner: 0.2}   # the local Learner runs in the main process
  training:
    replay_buffer_config: {type: PrioritizedEpisodeReplayBuffer, capacity: 1000000}
  reporting: {min_sample_timesteps_per_iteration: 1000, min_time_s_per_iteration: 0, metrics_num_episodes_for_smoothing: 5}
  moe_guide:
    demos: "shipped:Walker2d-v5"
    gap: 5
    num_demos: 10
    num_experts: 3
    bottleneck: 7
    scale: 0.01
    mapping: exponential
    beta0: 1.0
    decay: 0.999999
variants:
  - label: ER-only
    moe_guide: {method: er}
  - label: MoE-GUIDE (paper settings, pretraining)
    moe_guide: {method: moe_guide, l_min: 0.04, l_max: 0.5, steepness: 100, pretrain_steps: 50000}
  - label: MoE-GUIDE (calibrated)
    moe_guide: {method: moe_guide, l_min: auto, l_max: auto, steepness: 5}
