# `make run`: MoE-GUIDE against ER-only on a sparse point maze, 3 seeds each, in about 2-3 minutes on 2 cores.
#
# Task: rllib_moeguide/PointMaze_Medium-v0 (Gymnasium-Robotics' PointMaze_Medium with a fixed start and goal in
# opposite corners, cells (1, 1) and (6, 6), around walls): reward 1 for every step within 0.45 of the goal, 0 otherwise; the episode does not
# end there. Each action is applied for 5 simulator steps (action_repeat 5) and an episode has 120 actions (600
# simulator steps, Gymnasium-Robotics' episode length for this maze), so the final return is the number of those 120
# steps spent at the goal. A uniformly random policy reaches the goal in 0 of 100 such episodes (bench/RESULTS.md).
# Demonstrations: the shipped waypoint-planner expert (rllib_moeguide/demos/data/pointmaze_medium_planner.npz: 10
# episodes of a shortest-path planner with a PD controller, recorded at every simulator step, seed 0), state-only,
# every 5th state kept (gap 5), as in the paper. MoE-GUIDE: 3 autoencoder experts (bottleneck 2), l_min/l_max from
# the data (auto), exponential mapping s 5, kappa 1, beta0 1 decayed by 0.9998 per env step (beta 0.30 at the end).
# SAC (both arms alike): 2 x 64 networks, learning rates 1e-3, initial alpha 0.1, batch 256, one gradient update per
# 2 env steps (replay_ratio 0.5), prioritized replay, learning from step 500. Chosen among the candidates of
# bench/quickstart.py (bench/RESULTS.md, section "quickstart candidates"): with the paper's SAC settings (alpha 1.0,
# lr 3e-4) neither arm learnt much in 6k steps; with these, the U-maze separates the arms too, but by a few steps
# at the goal (7.0 vs 0.45 of 60; a random policy finds that goal in 4 % of episodes), the medium maze by ~58 of 120.
# Budget: 6,000 env steps, the candidates' (2026-12-24, issue 60; chosen after seeing the 4,800-step runs): at 4,800
# the arms separated beyond seed noise with BLAS's products (+2.4 std) but not with oneDNN's (+1.0 std: the same seeds,
# float rounding amplified by a sparse task); at 6,000 both do (BLAS +2.5 std, oneDNN +1.8 std; bench/quickstart_run,
# bench/quickstart_run_onednn).
name: quickstart
description: sparse PointMaze Medium (action repeat 5, 120-step episodes), ER-only vs MoE-GUIDE with a state-only planner demonstration, 3 seeds
stop_env_steps: 6000
seeds: [0, 1, 2]
checkpoint_every: 10
max_failures: 1
max_concurrent: 6
final_episodes: 10
reading: |
  The maze pays only for steps spent at the goal (at most 120 per episode), and ER-only's SAC has to find it by
  chance: at this budget it hardly ever does. MoE-GUIDE also rewards states that resemble the planner's
  demonstration (positions and velocities, every 5th state, no actions), which leads the agent along the corridor
  to the goal. "goal/checkpoints reached" is the share of the final episodes that got there.
  Next: the same maze at other sizes, gaps and demo counts (tune_configs/maze.yaml --budget 0.1 --dry-run), a paper
  sweep at a fraction of its budget (tune_configs/perfect.yaml --budget 0.05 --dry-run), or your own demonstrations
  (.moe_guide(demos="my_expert.npz"), see the README).
base:
  environment: {env: rllib_moeguide/PointMaze_Medium-v0, env_config: {action_repeat: 5, max_episode_steps: 120}}
  env_runners: {num_env_runners: 0}
  resources: {num_cpus_for_main_process: 0.2}
  learners: {num_cpus_per_learner: 0.2}   # the local Learner runs in the main process
  training:
    num_steps_sampled_before_learning_starts: 500
    initial_alpha: 0.1
    actor_lr: 0.001
    critic_lr: 0.001
    alpha_lr: 0.001
    replay_buffer_config: {type: PrioritizedEpisodeReplayBuffer, capacity: 100000}
  rl_module: {model_config: {fcnet_hiddens: [64, 64], fcnet_activation: relu, head_fcnet_hiddens: []}}
  reporting: {min_sample_timesteps_per_iteration: 480, min_time_s_per_iteration: 0}
  fast_path: {replay_ratio: 0.5}
  moe_guide:
    demos: "shipped:rllib_moeguide/PointMaze_Medium-v0"
    gap: 5
    num_experts: 3
    bottleneck: 2
    similarity_epochs: 1000
    l_min: auto
    l_max: auto
    steepness: 5
    scale: 1
    beta0: 1.0
    decay: 0.9998
    # No region-specific decay (the default of auto thresholds is novelty: recent): the maze has no rewarded pose to
    # guard against, and recent novelty did not help here (bench/RESULTS.md, medium-r5-fast: 50.7 +- 18.4 vs 58.7 +- 1.1).
    novelty: null
variants:
  - label: ER-only
    moe_guide: {method: er}
  - label: MoE-GUIDE
    moe_guide: {method: moe_guide}
