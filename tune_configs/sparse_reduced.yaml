# The paper's sparse, partially observable envs at a tenth of its budget: SparseWalker2d, SparseHalfCheetah
# and SparseAnt at 100k env steps per trial (the paper: 1M, 5 seeds), seeds 0-2, ER-only vs IR+pretraining vs MoE-GUIDE
# with the DEFAULT RECIPE (the same as tune_configs/reduced.yaml's), fixed before running (pre-registered in
# bench/RESULTS.md, "Sparse reduced table: pre-registration"). Written by hand.
#
# The envs: the dense MuJoCo env with the x coordinate omitted from the observations (as the dense envs already do)
# and a reward of +1 per checkpoint crossed (rllib_moeguide/envs/sparse.py; -1 in total for a fall); the paper at 1M:
# SparseAnt MoE-GUIDE 526.6 +- 5.1, IR+pretraining 530.6, ER-only 4.3; SparseHalfCheetah IR+pretraining 263.4 vs
# ER-only 89.3; SparseWalker2d 48.8 / 35.0 vs 23.5.
# MoE-GUIDE and IR+pretraining arms: the data and Table 9's model size only (bottleneck, experts; the perfect-expert
# demo counts); every other setting is a default of `.moe_guide()`: thresholds from the data, steepness 5, scale 1,
# beta0 1, novelty 'recent' (window 25), pretraining 'auto' = 0.1 x 100k = 10k env steps, decay 'auto' = 0.99999
# (MoE-GUIDE; IR+pretraining pays beta0 R_sim without decay, the paper's IR).
# Demonstrations: the shipped best tier of the matching dense env (SAC experts), every 5th state; their states have no
# x, like the sparse envs' observations. SAC: the paper's (Table 7), buffer 100k, prioritized replay, the fast path.
# Run one env at a time, each into its own output (resumable; trials keep their replay buffer in their checkpoints):
#   python -m rllib_moeguide.tune --config tune_configs/sparse_reduced.yaml --env rllib_moeguide/SparseAnt-v5 \
#       --output results/sparse-reduced-ant [--resume]
name: sparse_reduced
description: the paper's sparse envs at a tenth of its budget -- SparseWalker2d, SparseHalfCheetah, SparseAnt at 100k env steps, ER-only vs IR+pretraining vs MoE-GUIDE with the default recipe, 3 seeds
stop_env_steps: 100000
seeds: [0, 1, 2]
checkpoint_every: 5
max_failures: 3
max_concurrent: 9
final_episodes: 20
reading: |
  Each figure is the mean over seeds of each trial's last 20 episodes at 100k env steps (the paper: last 100 at 1M).
  The return of a sparse env is the checkpoints crossed (-1 for a fall); final_checkpoints.md is checkpoints reached per
  episode, checkpoints_reached.md the whole run (seeds that reached one, the first env step, falls). Verdict per env
  (pre-registered): a guided arm ahead of ER-only when its checkpoints per episode exceed ER-only's by more than the
  larger std over seeds.
base:
  env_runners: {num_env_runners: 0}
  resources: {num_cpus_for_main_process: 0.2}
  learners: {num_cpus_per_learner: 0.2}   # the local Learner runs in the main process
  training:
    replay_buffer_config: {type: PrioritizedEpisodeReplayBuffer, capacity: 100000}
  reporting: {min_sample_timesteps_per_iteration: 1000, min_time_s_per_iteration: 0, metrics_num_episodes_for_smoothing: 5}
variants:
  # SparseWalker2d: Table 9 bottleneck 7, 3 experts; 10 demo episodes.
  - label: ER-only
    environment: {env: rllib_moeguide/SparseWalker2d-v5}
    moe_guide: {method: er}
  - label: IR+pretraining
    environment: {env: rllib_moeguide/SparseWalker2d-v5}
    moe_guide: {method: ir_pretrain, demos: "shipped:Walker2d-v5", gap: 5, num_demos: 10, num_experts: 3, bottleneck: 7}
  - label: MoE-GUIDE
    environment: {env: rllib_moeguide/SparseWalker2d-v5}
    moe_guide: {method: moe_guide, demos: "shipped:Walker2d-v5", gap: 5, num_demos: 10, num_experts: 3, bottleneck: 7}
  # SparseHalfCheetah: bottleneck 7, 4 experts; 10 demo episodes.
  - label: ER-only
    environment: {env: rllib_moeguide/SparseHalfCheetah-v5}
    moe_guide: {method: er}
  - label: IR+pretraining
    environment: {env: rllib_moeguide/SparseHalfCheetah-v5}
    moe_guide: {method: ir_pretrain, demos: "shipped:HalfCheetah-v5", gap: 5, num_demos: 10, num_experts: 4, bottleneck: 7}
  - label: MoE-GUIDE
    environment: {env: rllib_moeguide/SparseHalfCheetah-v5}
    moe_guide: {method: moe_guide, demos: "shipped:HalfCheetah-v5", gap: 5, num_demos: 10, num_experts: 4, bottleneck: 7}
  # SparseAnt: bottleneck 10, 2 experts; 10 demo episodes.
  - label: ER-only
    environment: {env: rllib_moeguide/SparseAnt-v5}
    moe_guide: {method: er}
  - label: IR+pretraining
    environment: {env: rllib_moeguide/SparseAnt-v5}
    moe_guide: {method: ir_pretrain, demos: "shipped:Ant-v5", gap: 5, num_demos: 10, num_experts: 2, bottleneck: 10}
  - label: MoE-GUIDE
    environment: {env: rllib_moeguide/SparseAnt-v5}
    moe_guide: {method: moe_guide, demos: "shipped:Ant-v5", gap: 5, num_demos: 10, num_experts: 2, bottleneck: 10}
