# `make run`: MoE-GUIDE against ER-only on Swimmer with the shipped open-loop demonstration (paper's
# Swimmer settings, Table 8), 2 seeds each, sized to finish in about 1.5 minutes on 2 cores (fast replay path).
# At this budget (a few thousand env steps) neither method has converged: it shows the pipeline,
# the intrinsic reward at work (moe_guide/episode_intrinsic_return_mean) and the report, not the
# paper's final numbers. For those: tune_configs/perfect.yaml (1M steps) with --budget on a cluster.
name: quickstart
description: Swimmer-v5, ER-only vs MoE-GUIDE, 2 seeds, paper SAC networks
stop_env_steps: 2000
seeds: [0, 1]
checkpoint_every: 5
max_failures: 1
max_concurrent: 2
base:
  environment: {env: Swimmer-v5}
  env_runners: {num_env_runners: 0}
  training:
    num_steps_sampled_before_learning_starts: 500
    replay_buffer_config: {type: PrioritizedEpisodeReplayBuffer, capacity: 100000}
  reporting: {min_sample_timesteps_per_iteration: 250, min_time_s_per_iteration: 0, metrics_num_episodes_for_smoothing: 100}
  moe_guide:
    demos: "shipped:Swimmer-v5"
    gap: 5
    num_experts: 1
    bottleneck: 3
    l_min: 0.01
    l_max: 0.1
    steepness: 20
    scale: 1
    beta0: 1.0
    decay: 0.999999
variants:
  - label: ER-only
    moe_guide: {method: er}
  - label: MoE-GUIDE
    moe_guide: {method: moe_guide}
