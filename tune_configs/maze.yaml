# Sparse point mazes (rllib_moeguide/PointMaze_{UMaze,Medium,Large}-v0; see the README's environments section):
# maze size x demonstration gap x demonstration count, for ER-only, ER+RND and MoE-GUIDE. Written by hand.
#
# Sized for a cluster: 3 mazes x (ER-only + ER+RND + MoE-GUIDE at 3 gaps x 3 demo counts) x 5 seeds = 165 trials of
# 50k env steps (8.25M env steps; the README's sweep table gives the core-hours). On one 2-core box run a fraction:
#   python -m rllib_moeguide.tune --config tune_configs/maze.yaml --budget 0.1 --dry-run     # 5k steps, decay rescaled
#   python -m rllib_moeguide.tune --config tune_configs/maze.yaml --only MoE-GUIDE --budget 0.1
# Every maze: action repeat 5 (an action lasts 5 simulator steps) and Gymnasium-Robotics' episode length in
# simulator steps (300 / 600 / 800, so 60 / 120 / 160 actions); the return is the number of actions spent at the goal.
# Demonstrations: the shipped waypoint-planner expert of each maze (10 episodes, seed 0, recorded at every simulator
# step); gap g keeps every g-th state (the paper's default 5; 20 leaves ~6-16 states per episode on the way to the
# goal), num_demos n the first n episodes.
# SAC: as tune_configs/quickstart.yaml (2 x 64 networks, learning rates 1e-3, initial alpha 0.1, one update per 2 env
# steps): the paper's SAC settings (alpha 1, lr 3e-4) learnt too slowly in these mazes at budgets of thousands of
# steps (bench/RESULTS.md, "quickstart candidates"). MoE-GUIDE: 3 experts, bottleneck 2, thresholds from the data
# (auto), s 5, kappa 1, beta0 1, decay 0.99998 (beta 0.37 at 50k steps; --budget rescales it). ER+RND: beta0 0.1,
# the same decay (our choice: the paper's 1 % of the extrinsic reward is for dense rewards).
# Caveat, measured (bench/RESULTS.md, candidate large-r5-fast): in the large maze at 20k steps every MoE-GUIDE seed
# found the goal by ~10k, then two of three lost it again with these fast SAC settings; the final figures of long
# runs may show that instability rather than guidance. Not yet measured at 50k.
name: maze
description: sparse point mazes (UMaze, Medium, Large; action repeat 5), ER-only vs ER+RND vs MoE-GUIDE over demonstration gap and count, 5 seeds, 50k steps
stop_env_steps: 50000
seeds: [0, 1, 2, 3, 4]
checkpoint_every: 20
max_failures: 2
final_episodes: 100
reading: |
  Return = actions spent at the goal per episode; "goal/checkpoints reached" = the share of the final episodes that
  got there. Compare each MoE-GUIDE row with ER-only and ER+RND of the same maze; the setting names the gap and the
  number of demonstration episodes.
base:
  env_runners: {num_env_runners: 0}
  resources: {num_cpus_for_main_process: 0.2}
  learners: {num_cpus_per_learner: 0.2}
  training:
    num_steps_sampled_before_learning_starts: 500
    initial_alpha: 0.1
    actor_lr: 0.001
    critic_lr: 0.001
    alpha_lr: 0.001
    replay_buffer_config: {type: PrioritizedEpisodeReplayBuffer, capacity: 100000}
  rl_module: {model_config: {fcnet_hiddens: [64, 64], fcnet_activation: relu, head_fcnet_hiddens: []}}
  reporting: {min_sample_timesteps_per_iteration: 1000, min_time_s_per_iteration: 0}
  fast_path: {replay_ratio: 0.5}
  moe_guide:
    gap: 5
    num_experts: 3
    bottleneck: 2
    similarity_epochs: 1000
    l_min: auto
    l_max: auto
    steepness: 5
    scale: 1
    beta0: 1.0
    decay: 0.99998
    novelty: null   # as the quick start (see there); the default of auto thresholds would be novelty: recent
variants:
  # --- UMaze ---
  - label: ER-only
    environment: &umaze {env: rllib_moeguide/PointMaze_UMaze-v0, env_config: {action_repeat: 5, max_episode_steps: 60}}
    moe_guide: {method: er, demos: "shipped:rllib_moeguide/PointMaze_UMaze-v0"}
  - label: ER+RND
    environment: *umaze
    moe_guide: {method: er_rnd, beta0: 0.1, demos: "shipped:rllib_moeguide/PointMaze_UMaze-v0"}
  - label: MoE-GUIDE
    environment: *umaze
    moe_guide: {method: moe_guide, demos: "shipped:rllib_moeguide/PointMaze_UMaze-v0", gap: {grid_search: [1, 5, 20]}, num_demos: {grid_search: [1, 3, 10]}}
  # --- Medium ---
  - label: ER-only
    environment: &medium {env: rllib_moeguide/PointMaze_Medium-v0, env_config: {action_repeat: 5, max_episode_steps: 120}}
    moe_guide: {method: er, demos: "shipped:rllib_moeguide/PointMaze_Medium-v0"}
  - label: ER+RND
    environment: *medium
    moe_guide: {method: er_rnd, beta0: 0.1, demos: "shipped:rllib_moeguide/PointMaze_Medium-v0"}
  - label: MoE-GUIDE
    environment: *medium
    moe_guide: {method: moe_guide, demos: "shipped:rllib_moeguide/PointMaze_Medium-v0", gap: {grid_search: [1, 5, 20]}, num_demos: {grid_search: [1, 3, 10]}}
  # --- Large ---
  - label: ER-only
    environment: &large {env: rllib_moeguide/PointMaze_Large-v0, env_config: {action_repeat: 5, max_episode_steps: 160}}
    moe_guide: {method: er, demos: "shipped:rllib_moeguide/PointMaze_Large-v0"}
  - label: ER+RND
    environment: *large
    moe_guide: {method: er_rnd, beta0: 0.1, demos: "shipped:rllib_moeguide/PointMaze_Large-v0"}
  - label: MoE-GUIDE
    environment: *large
    moe_guide: {method: moe_guide, demos: "shipped:rllib_moeguide/PointMaze_Large-v0", gap: {grid_search: [1, 5, 20]}, num_demos: {grid_search: [1, 3, 10]}}
