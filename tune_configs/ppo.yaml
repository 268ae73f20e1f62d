# PPO (RLlib's, on-policy) with and without MoE-GUIDE: the medium point maze of `make run` and Swimmer-v5,
# 3 seeds, the default recipe (thresholds auto, steepness 5, decay sized to the run, pretraining for a tenth of it
# where the env can be reset to demonstration states).
#
# Budget: 300k env steps per trial. PPO learns from each transition once (10 epochs over its own batch) and needs more
# env steps than SAC: the common MuJoCo setting (Schulman et al. 2017, which these hyperparameters follow: 2048 steps
# per update, 10 epochs of 64-sample minibatches, lr 3e-4, gamma 0.99, GAE lambda 0.95, clip 0.2, 2 x 64 tanh
# networks) is 1M steps; 300k is where PPO on Swimmer is still far from done, so guidance has room to show, and the
# 12 trials fit in about 1.6 h of a 2-core box (measured: 1 h 36 min, 6 at once; PPO makes far more env steps per second
# than SAC here).
# The maze uses the `make run` task and similarity model (tune_configs/quickstart.yaml: 120-step episodes, reward per
# step at the goal, novelty off); Swimmer the reduced table's (tune_configs/reduced.yaml: 1 expert, bottleneck 3, the
# open-loop oscillator demonstration at gap 5).
name: ppo
algorithm: ppo
description: PPO ER-only vs PPO + MoE-GUIDE (default recipe) on the medium point maze and Swimmer-v5 at 300k env steps, 3 seeds
stop_env_steps: 300000
seeds: [0, 1, 2]
checkpoint_every: 10
max_failures: 2
max_concurrent: 6
final_episodes: 20
reading: |
  Each figure is the mean over seeds of each trial's last 20 episodes. MoE-GUIDE's bonus enters PPO's advantages
  (added to the rewards before GAE); the extrinsic return is the env's. Compare with SAC on the same tasks:
  tune_configs/quickstart.yaml (maze) and tune_configs/reduced.yaml (Swimmer).
base:
  env_runners: {num_env_runners: 0}
  resources: {num_cpus_for_main_process: 0.2}
  learners: {num_cpus_per_learner: 0.2}   # the local Learner runs in the main process
  training:
    train_batch_size_per_learner: 2048
    minibatch_size: 64
    num_epochs: 10
    lr: 0.0003
    gamma: 0.99
    lambda_: 0.95
    clip_param: 0.2
    entropy_coeff: 0.0
  rl_module: {model_config: {fcnet_hiddens: [64, 64], fcnet_activation: tanh}}
  reporting: {min_sample_timesteps_per_iteration: 2048, min_time_s_per_iteration: 0, metrics_num_episodes_for_smoothing: 5}
variants:
  - label: ER-only
    environment: {env: rllib_moeguide/PointMaze_Medium-v0, env_config: {action_repeat: 5, max_episode_steps: 120}}
    moe_guide: {method: er}
  - label: MoE-GUIDE
    environment: {env: rllib_moeguide/PointMaze_Medium-v0, env_config: {action_repeat: 5, max_episode_steps: 120}}
    moe_guide: {method: moe_guide, demos: "shipped:rllib_moeguide/PointMaze_Medium-v0", gap: 5, num_experts: 3, bottleneck: 2,
                similarity_epochs: 1000, novelty: null}
  - label: ER-only
    environment: {env: Swimmer-v5}
    moe_guide: {method: er}
  - label: MoE-GUIDE
    environment: {env: Swimmer-v5}
    moe_guide: {method: moe_guide, demos: "shipped:Swimmer-v5", gap: 5, num_demos: 1, num_experts: 1, bottleneck: 3}
