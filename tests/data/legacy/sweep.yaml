# Made by ci/make_legacy_fixture.py: one tiny trial, interrupted after its second checkpoint.
name: legacy
stop_env_steps: 3000
seeds: [0]
checkpoint_every: 1
max_failures: 0
base:
  environment: {env: Swimmer-v5, env_config: {max_episode_steps: 100}}
  env_runners: {num_env_runners: 0}
  training: {num_steps_sampled_before_learning_starts: 100, train_batch_size_per_learner: 16,
             replay_buffer_config: {type: PrioritizedEpisodeReplayBuffer, capacity: 5000}}
  rl_module: {model_config: {fcnet_hiddens: [16, 16], fcnet_activation: relu, head_fcnet_hiddens: []}}
  reporting: {min_sample_timesteps_per_iteration: 100, min_time_s_per_iteration: 0}
  moe_guide: {method: moe_guide, demos: "shipped:Swimmer-v5", gap: 5, num_experts: 1, bottleneck: 3,
              similarity_epochs: 50, l_min: 0.01, l_max: 0.1, steepness: 20, decay: 0.999}
