# Issue 59's reruns: the failed data arms of tune_configs/ablations.yaml (and both full-data arms) with guidance that
# sees motion (frame_stack: each state scored with its change over frame_offset = 1 env step) and/or a model sized to
# its data (num_experts / bottleneck 'auto'). Written by hand; pre-registered in bench/ablations/README.md ("Motion and
# model size: the bands, then the pre-registration"), committed before the first trial ran.
#
# Every arm is the ablation arm of tune_configs/ablations.yaml with the same data (the HalfCheetah arms keep gap 5 or
# 25: their direction comes from the frame offset, not from a changed gap) and the options in its label, chosen from
# the band measurement (bench/ablations/motion_bands.yaml, before any RL; labelled "chosen after the band check"):
#   HalfCheetah-v5 (10 episodes of the shipped SAC expert, gap 5; the Table 8 size 4 experts, bottleneck 7):
#     "MoE-GUIDE, velocities unobserved, stacked, auto size"  the 9 velocities unobserved; frame_stack, size auto
#     "MoE-GUIDE, gap 25, stacked, auto size"                 gap 25; frame_stack, size auto
#     "MoE-GUIDE, 1 demonstration, auto size"                 num_demos 1; size auto (no band meets the goals; this
#                                                             one pays the motion run backwards least)
#     "MoE-GUIDE, stacked"                                    the full-data default arm with frame_stack (4 x 7)
#   Swimmer-v5 (1 episode of the shipped open-loop expert, gap 5; 1 expert, bottleneck 3):
#     "MoE-GUIDE, velocities unobserved, stacked"             the 5 velocities unobserved; frame_stack (1 x 3)
#     "MoE-GUIDE, stacked"                                    the full-data default arm with frame_stack (1 x 3)
# Reference arms, NOT rerun (the prefix check of 2026-12-24 18:40 UTC on this code gave their kept seed-0 records'
# first 4 episodes to every float64 digit): HalfCheetah ER-only and MoE-GUIDE (bench/reduced_halfcheetah), Swimmer
# ER-only (bench/ablations_swimmer) and MoE-GUIDE (bench/reduced_swimmer).
#
# Run env by env, two arms (6 trials) per chunk, each into its own output (resumable across sessions with --resume):
#   python -m rllib_moeguide.tune --config tune_configs/ablations_motion.yaml --env Swimmer-v5 \
#       --only "MoE-GUIDE, velocities unobserved, stacked" --only "MoE-GUIDE, stacked" --output results/mot-sw-1 [--resume]
# then keep the records (python -m rllib_moeguide.tune.keep ... bench/ablations_motion_<env>/trials --planned 100000)
# and report with bench/ablations.py.
name: ablations_motion
description: issue 59 -- the failed data arms of the ablations with frame-stacked similarity and/or auto model size, and both full-data arms stacked; 100k env steps, 3 seeds, the ablations' verdict rule
stop_env_steps: 100000
seeds: [0, 1, 2]
checkpoint_every: 5          # iterations of 1000 env steps: a session's hard stop loses at most ~5k env steps a trial
max_failures: 3
max_concurrent: 6
final_episodes: 20
reading: |
  Each figure is the mean over seeds of each trial's last 20 episodes at 100k env steps (the paper: last 100 at 1M).
  Verdict per arm (pre-registered, the ablations' rule): against ER-only ahead / within / behind by more than the
  larger std over seeds; against the full-data default MoE-GUIDE arm kept (within or ahead) or lost (behind).
base:
  env_runners: {num_env_runners: 0}
  resources: {num_cpus_for_main_process: 0.2}
  learners: {num_cpus_per_learner: 0.2}   # the local Learner runs in the main process
  training:
    replay_buffer_config: {type: PrioritizedEpisodeReplayBuffer, capacity: 100000}
  reporting: {min_sample_timesteps_per_iteration: 1000, min_time_s_per_iteration: 0, metrics_num_episodes_for_smoothing: 5}
variants:
  # ---------------------------------------------------------------- HalfCheetah-v5
  - label: MoE-GUIDE, velocities unobserved, stacked, auto size
    environment: {env: HalfCheetah-v5}
    moe_guide: {method: moe_guide, demos: "shipped:HalfCheetah-v5", gap: 5, num_demos: 10, num_experts: auto, bottleneck: auto,
                unobserved_features: [vx, vz, vangle, vbthigh, vbshin, vbfoot, vfthigh, vfshin, vffoot], frame_stack: true}
  - label: MoE-GUIDE, gap 25, stacked, auto size
    environment: {env: HalfCheetah-v5}
    moe_guide: {method: moe_guide, demos: "shipped:HalfCheetah-v5", gap: 25, num_demos: 10, num_experts: auto, bottleneck: auto,
                frame_stack: true}
  - label: MoE-GUIDE, 1 demonstration, auto size
    environment: {env: HalfCheetah-v5}
    moe_guide: {method: moe_guide, demos: "shipped:HalfCheetah-v5", gap: 5, num_demos: 1, num_experts: auto, bottleneck: auto}
  - label: MoE-GUIDE, stacked
    environment: {env: HalfCheetah-v5}
    moe_guide: {method: moe_guide, demos: "shipped:HalfCheetah-v5", gap: 5, num_demos: 10, num_experts: 4, bottleneck: 7,
                frame_stack: true}
  # ---------------------------------------------------------------- Swimmer-v5
  - label: MoE-GUIDE, velocities unobserved, stacked
    environment: {env: Swimmer-v5}
    moe_guide: {method: moe_guide, demos: "shipped:Swimmer-v5", gap: 5, num_demos: 1, num_experts: 1, bottleneck: 3,
                unobserved_features: [vx, vy, vangle, vjoint1, vjoint2], frame_stack: true}
  - label: MoE-GUIDE, stacked
    environment: {env: Swimmer-v5}
    moe_guide: {method: moe_guide, demos: "shipped:Swimmer-v5", gap: 5, num_demos: 1, num_experts: 1, bottleneck: 3,
                frame_stack: true}
