# The paper's ablations at a tenth of its budget, on the two bodies where the default recipe is ahead of ER-only beyond
# seed noise and of its own pretraining control (the reduced table: HalfCheetah-v5 and Swimmer-v5). Written by hand.
# Pre-registered in bench/RESULTS.md ("Ablations: pre-registration"), committed before the first trial ran.
#
# Every arm is the reduced table's DEFAULT RECIPE (tune_configs/reduced.yaml: thresholds 'auto', steepness 5, scale 1,
# beta0 1, novelty 'auto' -> 'recent', pretraining 'auto' = 10k env steps, decay 'auto' = 0.99999 -> beta 0.368 at 100k;
# the paper's Table 8 model size per env; the shipped best tier, every 5th state) with EXACTLY ONE THING CHANGED, named
# in its label:
#   HalfCheetah-v5 (10 episodes of the shipped SAC expert, gap 5, 4 experts, bottleneck 7):
#     "MoE-GUIDE, 1 demonstration"        num_demos 1 (200 states instead of 2,000)
#     "MoE-GUIDE, gap 25"                 gap 25 (10 episodes, 400 states)
#     "MoE-GUIDE, velocities unobserved"  the 9 velocity features never observed (unobserved_features)
#     "MoE-GUIDE, imperfect expert"       the shipped open-loop tier (return ~490, 8 % of the sac tier's: the paper's
#                                         "very poor expert" case) instead of the sac tier
#     "MoE-GUIDE, decay to 0.05 beta0"    decay 0.05**(1/1e5) = 0.999970043126 (beta 0.05 at 100k instead of 0.368)
#     "MoE-GUIDE, decay to 0.9 beta0"     decay 0.9**(1/1e5) = 0.999998946395 (beta 0.9 at 100k)
#     "MoE-GUIDE, paper thresholds"       the paper's Table 8 l_min 0.1, l_max 0.9, steepness 100 instead of 'auto' /
#                                         'auto' / 5 (one setting: the mapping; novelty pinned to 'recent', which
#                                         'auto' resolves to for the default arm, so it does not change with it)
#     "ER+RND", "ER+ICM"                  the paper's baselines with its settings (beta0 0.01, 128 features, 256
#                                         hidden, lr 3e-4; decay 'auto' as every arm; no pretraining, as ER-only)
#   Swimmer-v5 (1 episode of the shipped open-loop expert, 1000 states; gap 5, 1 expert, bottleneck 3):
#     "MoE-GUIDE, gap 25" / "MoE-GUIDE, gap 100"   40 / 10 states instead of 200
#     "MoE-GUIDE, velocities unobserved"            the 5 velocity features never observed
#     "MoE-GUIDE, 30 % of features unobserved"      each feature missing in a seeded 30 % of the states
#     "MoE-GUIDE, imperfect expert"                 the shipped open-loop-half tier (an oscillator at half the best
#                                                   tier's return: 171.8 vs 346.2, `demos search --target-return 173`)
#                                                   instead of the open-loop tier
# Reference arms, NOT rerun unless the training code has changed since they ran: "ER-only" and "MoE-GUIDE" of the
# reduced table (HalfCheetah: bench/reduced_halfcheetah; Swimmer: MoE-GUIDE bench/reduced_swimmer, ER-only
# bench/repro_swimmer_100k), same settings and seeds as below. bench/RESULTS.md ("Ablations: pre-registration") says
# how that was checked: Swimmer's ER-only did differ, so it was rerun with the arms' code (its records are in
# bench/ablations_swimmer).
#
# Results (all 42 trials, 2026-12-21 to 12-24): the README's "Ablations" table, bench/ablations/README.md (the
# verdicts as each chunk landed and the diagnoses), docs/demonstrations.md ("Will my demonstrations help?").
#
# Run env by env and arm by arm, each chunk into its own output (resumable across sessions with --resume):
#   python -m rllib_moeguide.tune --config tune_configs/ablations.yaml --env HalfCheetah-v5 \
#       --only "MoE-GUIDE, 1 demonstration" --only "MoE-GUIDE, gap 25" --output results/abl-hc-1 [--resume]
# then keep the records (python -m rllib_moeguide.tune.keep ... bench/ablations_<env>/trials --planned 100000) and
# report with bench/ablations.py.
name: ablations
description: the paper's ablations at 100k env steps on HalfCheetah-v5 and Swimmer-v5 -- fewer, gappier, feature-less and imperfect demonstrations, decay, thresholds, RND/ICM; one change per arm against the default recipe, 3 seeds
stop_env_steps: 100000
seeds: [0, 1, 2]
checkpoint_every: 5          # iterations of 1000 env steps: a session's hard stop loses at most ~5k env steps a trial
max_failures: 3
max_concurrent: 6
final_episodes: 20
reading: |
  Each figure is the mean over seeds of each trial's last 20 episodes at 100k env steps (the paper: last 100 at 1M).
  Verdict per arm (pre-registered): against ER-only ahead / within / behind by more than the larger std over seeds;
  against the full-data default MoE-GUIDE arm kept (within or ahead) or lost (behind). Sum R_sim per episode
  (final_intrinsic.md) is how much guidance was actually paid.
base:
  env_runners: {num_env_runners: 0}
  resources: {num_cpus_for_main_process: 0.2}
  learners: {num_cpus_per_learner: 0.2}   # the local Learner runs in the main process
  training:
    replay_buffer_config: {type: PrioritizedEpisodeReplayBuffer, capacity: 100000}
  reporting: {min_sample_timesteps_per_iteration: 1000, min_time_s_per_iteration: 0, metrics_num_episodes_for_smoothing: 5}
variants:
  # ---------------------------------------------------------------- HalfCheetah-v5
  # Reference arms (the reduced table's; reused, see the header).
  - label: ER-only
    environment: {env: HalfCheetah-v5}
    moe_guide: {method: er}
  - label: MoE-GUIDE
    environment: {env: HalfCheetah-v5}
    moe_guide: {method: moe_guide, demos: "shipped:HalfCheetah-v5", gap: 5, num_demos: 10, num_experts: 4, bottleneck: 7}
  # H1: fewer and gappier demonstrations.
  - label: MoE-GUIDE, 1 demonstration
    environment: {env: HalfCheetah-v5}
    moe_guide: {method: moe_guide, demos: "shipped:HalfCheetah-v5", gap: 5, num_demos: 1, num_experts: 4, bottleneck: 7}
  - label: MoE-GUIDE, gap 25
    environment: {env: HalfCheetah-v5}
    moe_guide: {method: moe_guide, demos: "shipped:HalfCheetah-v5", gap: 25, num_demos: 10, num_experts: 4, bottleneck: 7}
  # H2: demonstrations recorded without the velocity sensors.
  - label: MoE-GUIDE, velocities unobserved
    environment: {env: HalfCheetah-v5}
    moe_guide: {method: moe_guide, demos: "shipped:HalfCheetah-v5", gap: 5, num_demos: 10, num_experts: 4, bottleneck: 7,
                unobserved_features: [vx, vz, vangle, vbthigh, vbshin, vbfoot, vfthigh, vfshin, vffoot]}
  # H3: a very poor expert.
  - label: MoE-GUIDE, imperfect expert
    environment: {env: HalfCheetah-v5}
    moe_guide: {method: moe_guide, demos: "shipped:HalfCheetah-v5@open-loop", gap: 5, num_demos: 10, num_experts: 4, bottleneck: 7}
  # H4: beta decaying too fast / too slowly.
  - label: MoE-GUIDE, decay to 0.05 beta0
    environment: {env: HalfCheetah-v5}
    moe_guide: {method: moe_guide, demos: "shipped:HalfCheetah-v5", gap: 5, num_demos: 10, num_experts: 4, bottleneck: 7,
                decay: 0.999970043126}
  - label: MoE-GUIDE, decay to 0.9 beta0
    environment: {env: HalfCheetah-v5}
    moe_guide: {method: moe_guide, demos: "shipped:HalfCheetah-v5", gap: 5, num_demos: 10, num_experts: 4, bottleneck: 7,
                decay: 0.999998946395}
  # H6: the paper's hand-set mapping (Table 8) instead of 'auto'.
  - label: MoE-GUIDE, paper thresholds
    environment: {env: HalfCheetah-v5}
    moe_guide: {method: moe_guide, demos: "shipped:HalfCheetah-v5", gap: 5, num_demos: 10, num_experts: 4, bottleneck: 7,
                l_min: 0.1, l_max: 0.9, steepness: 100, novelty: recent}
  # H5: the paper's exploration baselines.
  - label: ER+RND
    environment: {env: HalfCheetah-v5}
    moe_guide: {method: er_rnd}
  - label: ER+ICM
    environment: {env: HalfCheetah-v5}
    moe_guide: {method: er_icm}
  # ---------------------------------------------------------------- Swimmer-v5
  # Reference arms (reused, see the header).
  - label: ER-only
    environment: {env: Swimmer-v5}
    moe_guide: {method: er}
  - label: MoE-GUIDE
    environment: {env: Swimmer-v5}
    moe_guide: {method: moe_guide, demos: "shipped:Swimmer-v5", gap: 5, num_demos: 1, num_experts: 1, bottleneck: 3}
  # H1.
  - label: MoE-GUIDE, gap 25
    environment: {env: Swimmer-v5}
    moe_guide: {method: moe_guide, demos: "shipped:Swimmer-v5", gap: 25, num_demos: 1, num_experts: 1, bottleneck: 3}
  - label: MoE-GUIDE, gap 100
    environment: {env: Swimmer-v5}
    moe_guide: {method: moe_guide, demos: "shipped:Swimmer-v5", gap: 100, num_demos: 1, num_experts: 1, bottleneck: 3}
  # H2.
  - label: MoE-GUIDE, velocities unobserved
    environment: {env: Swimmer-v5}
    moe_guide: {method: moe_guide, demos: "shipped:Swimmer-v5", gap: 5, num_demos: 1, num_experts: 1, bottleneck: 3,
                unobserved_features: [vx, vy, vangle, vjoint1, vjoint2]}
  - label: MoE-GUIDE, 30 % of features unobserved
    environment: {env: Swimmer-v5}
    moe_guide: {method: moe_guide, demos: "shipped:Swimmer-v5", gap: 5, num_demos: 1, num_experts: 1, bottleneck: 3,
                unobserved_fraction: 0.3}
  # H3.
  - label: MoE-GUIDE, imperfect expert
    environment: {env: Swimmer-v5}
    moe_guide: {method: moe_guide, demos: "shipped:Swimmer-v5@open-loop-half", gap: 5, num_demos: 1, num_experts: 1, bottleneck: 3}
