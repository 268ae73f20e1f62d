# Issue 59, a follow-up arm chosen AFTER seeing chunk 3's result (labelled: not part of the pre-registered test M1,
# which had failed before this file was written). Pre-registered in bench/ablations/README.md ("Follow-up: the held
# pose bounded (k 2)"), committed before its first trial ran.
#
# Chunk 3 (`MoE-GUIDE, velocities unobserved, stacked, auto size`, tune_configs/ablations_motion.yaml) ended within
# ER-only; its trained agents against their band showed why: a state paired with its change over 1 env step tells the
# direction of motion (the demonstrated poses run backwards paid 0.014) but not motion itself (the same poses held
# still paid 0.963). The band measurement that followed (bench/ablations/motion_bands_heldpose.yaml, no RL) found that
# pairing each state with the frame 2 env steps back bounds the held pose -- held still 0.251, held-out demonstration
# states 0.968, run backwards 0.005, uniform-random states 0.329 (the full-data band: 0.342) -- the only candidate
# meeting every goal of issue 59 item 3 and a held-pose bound. This arm trains with that band:
#   HalfCheetah-v5, the 10 shipped episodes at gap 5 with the 9 velocity features unobserved (the ablation's data),
#   frame_stack with frame_offset 2, the Table 8 size 4 experts x bottleneck 7 (the size measured).
# References, not rerun: HalfCheetah ER-only 4199.8 ± 540.6 and MoE-GUIDE 5210.3 ± 502.4 (bench/reduced_halfcheetah).
#
#   python -m rllib_moeguide.tune --config tune_configs/ablations_motion_k2.yaml --output results/mot-k2 [--resume]
# then python -m rllib_moeguide.tune.keep results/mot-k2/ablations_motion_k2 bench/ablations_motion_halfcheetah/trials
# --planned 100000, and python bench/ablations.py --readme.
name: ablations_motion_k2
description: issue 59 follow-up (chosen after chunk 3's result, labelled) -- HalfCheetah velocities unobserved, frame-stacked over 2 env steps; 100k env steps, 3 seeds, the ablations' verdict rule
stop_env_steps: 100000
seeds: [0, 1, 2]
checkpoint_every: 5          # iterations of 1000 env steps: a session's hard stop loses at most ~5k env steps a trial
max_failures: 3
max_concurrent: 3
final_episodes: 20
reading: |
  A follow-up chosen after chunk 3's result (labelled; it cannot count for issue 59's pre-registered test M1).
  Each figure is the mean over seeds of each trial's last 20 episodes at 100k env steps. Verdict (the ablations'
  rule): against ER-only ahead / within / behind by more than the larger std over seeds; against the full-data
  default MoE-GUIDE arm kept (within or ahead) or lost (behind).
base:
  env_runners: {num_env_runners: 0}
  resources: {num_cpus_for_main_process: 0.2}
  learners: {num_cpus_per_learner: 0.2}   # the local Learner runs in the main process
  training:
    replay_buffer_config: {type: PrioritizedEpisodeReplayBuffer, capacity: 100000}
  reporting: {min_sample_timesteps_per_iteration: 1000, min_time_s_per_iteration: 0, metrics_num_episodes_for_smoothing: 5}
variants:
  - label: MoE-GUIDE, velocities unobserved, stacked, k 2
    environment: {env: HalfCheetah-v5}
    moe_guide: {method: moe_guide, demos: "shipped:HalfCheetah-v5", gap: 5, num_demos: 10, num_experts: 4, bottleneck: 7,
                unobserved_features: [vx, vz, vangle, vbthigh, vbshin, vbfoot, vfthigh, vfshin, vffoot], frame_stack: true,
                frame_offset: 2}
