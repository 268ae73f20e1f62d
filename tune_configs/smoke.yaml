# CI smoke sweep: two tiny trials (ER-only vs MoE-GUIDE) on Pendulum-sized budgets; well under 2 minutes.
name: smoke
description: ER-only vs MoE-GUIDE on Swimmer (episodes cut at 100 steps), 400 env steps each, tiny networks
stop_env_steps: 400
seeds: [0]
checkpoint_every: 2
max_failures: 0
max_concurrent: 2
base:
  environment: {env: Swimmer-v5, env_config: {max_episode_steps: 100}}
  env_runners: {num_env_runners: 0}
  training: {num_steps_sampled_before_learning_starts: 100, train_batch_size_per_learner: 32}
  rl_module: {model_config: {fcnet_hiddens: [32, 32], fcnet_activation: relu, head_fcnet_hiddens: []}}
  reporting: {min_sample_timesteps_per_iteration: 100, min_time_s_per_iteration: 0}
  moe_guide:
    demos: "shipped:Swimmer-v5"
    gap: 5
    num_experts: 1
    bottleneck: 3
    similarity_epochs: 200
    l_min: 0.01
    l_max: 0.1
    steepness: 20
    scale: 1
    pretrain_steps: 0   # as before the default recipe (the default 'auto' would pretrain moe_guide for a tenth of the run)
variants:
  - label: ER-only
    moe_guide: {method: er}
  - label: MoE-GUIDE
    moe_guide: {method: moe_guide, decay: 0.999999}
