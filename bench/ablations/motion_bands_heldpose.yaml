# Issue 59, a follow-up chosen AFTER seeing chunk 3's result (HalfCheetah velocities unobserved, stacked, auto size:
# within ER-only; its band pays the demonstrated poses held still 0.963 per state): can a stacked band bound what a
# held pose earns without losing the held-out demonstration states? Bands only, no RL
# (`python bench/guidance.py --config bench/ablations/motion_bands_heldpose.yaml`); not pre-registered.
# Each arm is HalfCheetah's `MoE-GUIDE, velocities unobserved, stacked` (4 experts, bottleneck 7) with one change:
# the frame offset k (2, 3) or l_min from a lower quantile of the held-out losses (auto_min_quantile 0.5 or 0.75
# instead of 0.95).
name: motion_bands_heldpose
description: stacked velocity-blind HalfCheetah bands with a larger frame offset or a tighter l_min
stop_env_steps: 100000
seeds: [0]
base:
  env_runners: {num_env_runners: 0}
  training:
    replay_buffer_config: {type: PrioritizedEpisodeReplayBuffer, capacity: 100000}
variants:
  - label: MoE-GUIDE, velocities unobserved, stacked
    environment: {env: HalfCheetah-v5}
    moe_guide: {method: moe_guide, demos: "shipped:HalfCheetah-v5", gap: 5, num_demos: 10, num_experts: 4, bottleneck: 7,
                unobserved_features: [vx, vz, vangle, vbthigh, vbshin, vbfoot, vfthigh, vfshin, vffoot], frame_stack: true}
  - label: MoE-GUIDE, velocities unobserved, stacked, k 2
    environment: {env: HalfCheetah-v5}
    moe_guide: {method: moe_guide, demos: "shipped:HalfCheetah-v5", gap: 5, num_demos: 10, num_experts: 4, bottleneck: 7,
                unobserved_features: [vx, vz, vangle, vbthigh, vbshin, vbfoot, vfthigh, vfshin, vffoot], frame_stack: true,
                frame_offset: 2}
  - label: MoE-GUIDE, velocities unobserved, stacked, k 3
    environment: {env: HalfCheetah-v5}
    moe_guide: {method: moe_guide, demos: "shipped:HalfCheetah-v5", gap: 5, num_demos: 10, num_experts: 4, bottleneck: 7,
                unobserved_features: [vx, vz, vangle, vbthigh, vbshin, vbfoot, vfthigh, vfshin, vffoot], frame_stack: true,
                frame_offset: 3}
  - label: MoE-GUIDE, velocities unobserved, stacked, l_min q0.75
    environment: {env: HalfCheetah-v5}
    moe_guide: {method: moe_guide, demos: "shipped:HalfCheetah-v5", gap: 5, num_demos: 10, num_experts: 4, bottleneck: 7,
                unobserved_features: [vx, vz, vangle, vbthigh, vbshin, vbfoot, vfthigh, vfshin, vffoot], frame_stack: true,
                auto_min_quantile: 0.75}
  - label: MoE-GUIDE, velocities unobserved, stacked, l_min q0.5
    environment: {env: HalfCheetah-v5}
    moe_guide: {method: moe_guide, demos: "shipped:HalfCheetah-v5", gap: 5, num_demos: 10, num_experts: 4, bottleneck: 7,
                unobserved_features: [vx, vz, vangle, vbthigh, vbshin, vbfoot, vfthigh, vfshin, vffoot], frame_stack: true,
                auto_min_quantile: 0.5}
