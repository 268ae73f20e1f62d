# The paper's main table at a tenth of its budget: Hopper, Walker2d, HalfCheetah and Ant at 100k env steps
# per trial (the paper: 1M, 5 seeds), seeds 0-2, ER-only vs MoE-GUIDE with the DEFAULT RECIPE -- the same for every
# env, fixed before running (pre-registered in bench/RESULTS.md, "Reduced table: pre-registration"). Written by hand.
#
# MoE-GUIDE arm: nothing but the data and the paper's per-env model size (Table 8: bottleneck, experts; the demo counts
# of the perfect-expert table); every other setting is a default of `.moe_guide()` (rllib_moeguide/rllib/section.py):
#   thresholds l_min/l_max from the data (None -> 'auto': 95th percentile of held-out demo states' loss / median loss
#   of random-policy states), steepness 5, scale 1, beta0 1, novelty 'recent' (window 25), pretraining 'auto' = 0.1 x
#   planned_env_steps = 10k env steps, decay 'auto' = 0.999999**(1e6/100k) = 0.99999 (beta 0.368 at 100k, the paper's
#   beta at 1M). The sweep sets planned_env_steps to stop_env_steps (scaled by --budget).
# ER+pretraining: the control of the pretraining in the recipe (the same 'auto' 10k env steps, no intrinsic reward);
#   run for every env where MoE-GUIDE comes out ahead (`--only ER+pretraining --env ID`).
# Swimmer-v5: the default recipe's MoE-GUIDE arm only, to check it reproduces the explicit arm of repro_swimmer.yaml
#   ("MoE-GUIDE (calibrated, recent novelty, pretraining)": 327.8 +- 4.9 on seeds 0-2; its ER-only: 48.6 +- 6.9).
# Demonstrations: the shipped best tier (`shipped:<env>`: SAC experts for Hopper/Walker2d/HalfCheetah/Ant, the
#   open-loop oscillator for Swimmer), every 5th state. Walker2d, HalfCheetah and Ant's experts are at 31-45 % of the
#   paper's experts' returns (README, shipped table): this is also the paper's imperfect-expert setting.
# SAC: the paper's (Table 7) through MoEGuideConfig's defaults; buffer 100k (= the paper's 1M at this budget: it
#   never fills), RLlib's default learning start and prioritized replay, the fast path.
# Run one env at a time, each into its own output (resumable across sessions; trials keep their replay buffer in
# their checkpoints, so a resumed trial learns on from the buffer it had):
#   python -m rllib_moeguide.tune --config tune_configs/reduced.yaml --env Hopper-v5 --only ER-only --only MoE-GUIDE \
#       --output results/reduced-hopper [--resume]
name: reduced
description: the paper's table at a tenth of its budget -- Hopper, Walker2d, HalfCheetah, Ant (and Swimmer's MoE-GUIDE arm) at 100k env steps, ER-only vs MoE-GUIDE with the default recipe, ER+pretraining as control, 3 seeds
stop_env_steps: 100000
seeds: [0, 1, 2]
checkpoint_every: 5          # iterations of 1000 env steps: a session's hard stop loses at most ~5k env steps a trial
max_failures: 3
max_concurrent: 6
final_episodes: 20
reading: |
  Each figure is the mean over seeds of each trial's last 20 episodes at 100k env steps (the paper: last 100 at 1M).
  Verdict per env (pre-registered): MoE-GUIDE ahead of / within / behind ER-only by more than the larger std over
  seeds. Sum R_sim per episode (final_intrinsic.md) is how much guidance was actually paid.
base:
  env_runners: {num_env_runners: 0}
  resources: {num_cpus_for_main_process: 0.2}
  learners: {num_cpus_per_learner: 0.2}   # the local Learner runs in the main process
  training:
    replay_buffer_config: {type: PrioritizedEpisodeReplayBuffer, capacity: 100000}
  reporting: {min_sample_timesteps_per_iteration: 1000, min_time_s_per_iteration: 0, metrics_num_episodes_for_smoothing: 5}
variants:
  # Hopper-v5: Table 8 bottleneck 4, 2 experts; 4 demo episodes.
  - label: ER-only
    environment: {env: Hopper-v5}
    moe_guide: {method: er}
  - label: MoE-GUIDE
    environment: {env: Hopper-v5}
    moe_guide: {method: moe_guide, demos: "shipped:Hopper-v5", gap: 5, num_demos: 4, num_experts: 2, bottleneck: 4}
  - label: ER+pretraining
    environment: {env: Hopper-v5}
    moe_guide: {method: er_pretrain, demos: "shipped:Hopper-v5", gap: 5, num_demos: 4}
  # Walker2d-v5: bottleneck 7, 3 experts; 10 demo episodes.
  - label: ER-only
    environment: {env: Walker2d-v5}
    moe_guide: {method: er}
  - label: MoE-GUIDE
    environment: {env: Walker2d-v5}
    moe_guide: {method: moe_guide, demos: "shipped:Walker2d-v5", gap: 5, num_demos: 10, num_experts: 3, bottleneck: 7}
  - label: ER+pretraining
    environment: {env: Walker2d-v5}
    moe_guide: {method: er_pretrain, demos: "shipped:Walker2d-v5", gap: 5, num_demos: 10}
  # HalfCheetah-v5: bottleneck 7, 4 experts; 10 demo episodes.
  - label: ER-only
    environment: {env: HalfCheetah-v5}
    moe_guide: {method: er}
  - label: MoE-GUIDE
    environment: {env: HalfCheetah-v5}
    moe_guide: {method: moe_guide, demos: "shipped:HalfCheetah-v5", gap: 5, num_demos: 10, num_experts: 4, bottleneck: 7}
  - label: ER+pretraining
    environment: {env: HalfCheetah-v5}
    moe_guide: {method: er_pretrain, demos: "shipped:HalfCheetah-v5", gap: 5, num_demos: 10}
  # Ant-v5: bottleneck 10, 2 experts; 10 demo episodes.
  - label: ER-only
    environment: {env: Ant-v5}
    moe_guide: {method: er}
  - label: MoE-GUIDE
    environment: {env: Ant-v5}
    moe_guide: {method: moe_guide, demos: "shipped:Ant-v5", gap: 5, num_demos: 10, num_experts: 2, bottleneck: 10}
  - label: ER+pretraining
    environment: {env: Ant-v5}
    moe_guide: {method: er_pretrain, demos: "shipped:Ant-v5", gap: 5, num_demos: 10}
  # Swimmer-v5: bottleneck 3, 1 expert; 1 demo episode. The default recipe's arm only (see the header).
  - label: MoE-GUIDE
    environment: {env: Swimmer-v5}
    moe_guide: {method: moe_guide, demos: "shipped:Swimmer-v5", gap: 5, num_demos: 1, num_experts: 1, bottleneck: 3}
