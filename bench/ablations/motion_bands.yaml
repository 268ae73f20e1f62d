# Issue 59, item 3: the bands the four failed data arms (and both full-data arms) would train with, plain and with the
# new options, measured before any RL run (`python bench/guidance.py --config bench/ablations/motion_bands.yaml`).
# Not a sweep to run: each arm is the ablation arm of tune_configs/ablations.yaml with the options in its label.
name: motion_bands
description: issue 59's band candidates -- frame stacking (k = 1) and auto model size on the failed ablation arms
stop_env_steps: 100000
seeds: [0]
base:
  env_runners: {num_env_runners: 0}
  training:
    replay_buffer_config: {type: PrioritizedEpisodeReplayBuffer, capacity: 100000}
variants:
  # ---------------------------------------------------------------- HalfCheetah-v5
  - label: MoE-GUIDE
    environment: {env: HalfCheetah-v5}
    moe_guide: {method: moe_guide, demos: "shipped:HalfCheetah-v5", gap: 5, num_demos: 10, num_experts: 4, bottleneck: 7}
  - label: MoE-GUIDE, stacked
    environment: {env: HalfCheetah-v5}
    moe_guide: {method: moe_guide, demos: "shipped:HalfCheetah-v5", gap: 5, num_demos: 10, num_experts: 4, bottleneck: 7,
                frame_stack: true}
  - label: MoE-GUIDE, velocities unobserved
    environment: {env: HalfCheetah-v5}
    moe_guide: {method: moe_guide, demos: "shipped:HalfCheetah-v5", gap: 5, num_demos: 10, num_experts: 4, bottleneck: 7,
                unobserved_features: [vx, vz, vangle, vbthigh, vbshin, vbfoot, vfthigh, vfshin, vffoot]}
  - label: MoE-GUIDE, velocities unobserved, stacked
    environment: {env: HalfCheetah-v5}
    moe_guide: {method: moe_guide, demos: "shipped:HalfCheetah-v5", gap: 5, num_demos: 10, num_experts: 4, bottleneck: 7,
                unobserved_features: [vx, vz, vangle, vbthigh, vbshin, vbfoot, vfthigh, vfshin, vffoot], frame_stack: true}
  - label: MoE-GUIDE, velocities unobserved, stacked, auto size
    environment: {env: HalfCheetah-v5}
    moe_guide: {method: moe_guide, demos: "shipped:HalfCheetah-v5", gap: 5, num_demos: 10, num_experts: auto, bottleneck: auto,
                unobserved_features: [vx, vz, vangle, vbthigh, vbshin, vbfoot, vfthigh, vfshin, vffoot], frame_stack: true}
  - label: MoE-GUIDE, 1 demonstration
    environment: {env: HalfCheetah-v5}
    moe_guide: {method: moe_guide, demos: "shipped:HalfCheetah-v5", gap: 5, num_demos: 1, num_experts: 4, bottleneck: 7}
  - label: MoE-GUIDE, 1 demonstration, auto size
    environment: {env: HalfCheetah-v5}
    moe_guide: {method: moe_guide, demos: "shipped:HalfCheetah-v5", gap: 5, num_demos: 1, num_experts: auto, bottleneck: auto}
  - label: MoE-GUIDE, 1 demonstration, stacked
    environment: {env: HalfCheetah-v5}
    moe_guide: {method: moe_guide, demos: "shipped:HalfCheetah-v5", gap: 5, num_demos: 1, num_experts: 4, bottleneck: 7,
                frame_stack: true}
  - label: MoE-GUIDE, 1 demonstration, stacked, auto size
    environment: {env: HalfCheetah-v5}
    moe_guide: {method: moe_guide, demos: "shipped:HalfCheetah-v5", gap: 5, num_demos: 1, num_experts: auto, bottleneck: auto,
                frame_stack: true}
  - label: MoE-GUIDE, gap 25
    environment: {env: HalfCheetah-v5}
    moe_guide: {method: moe_guide, demos: "shipped:HalfCheetah-v5", gap: 25, num_demos: 10, num_experts: 4, bottleneck: 7}
  - label: MoE-GUIDE, gap 25, auto size
    environment: {env: HalfCheetah-v5}
    moe_guide: {method: moe_guide, demos: "shipped:HalfCheetah-v5", gap: 25, num_demos: 10, num_experts: auto, bottleneck: auto}
  - label: MoE-GUIDE, gap 25, stacked
    environment: {env: HalfCheetah-v5}
    moe_guide: {method: moe_guide, demos: "shipped:HalfCheetah-v5", gap: 25, num_demos: 10, num_experts: 4, bottleneck: 7,
                frame_stack: true}
  - label: MoE-GUIDE, gap 25, stacked, auto size
    environment: {env: HalfCheetah-v5}
    moe_guide: {method: moe_guide, demos: "shipped:HalfCheetah-v5", gap: 25, num_demos: 10, num_experts: auto, bottleneck: auto,
                frame_stack: true}
  # ---------------------------------------------------------------- Swimmer-v5
  - label: MoE-GUIDE
    environment: {env: Swimmer-v5}
    moe_guide: {method: moe_guide, demos: "shipped:Swimmer-v5", gap: 5, num_demos: 1, num_experts: 1, bottleneck: 3}
  - label: MoE-GUIDE, stacked
    environment: {env: Swimmer-v5}
    moe_guide: {method: moe_guide, demos: "shipped:Swimmer-v5", gap: 5, num_demos: 1, num_experts: 1, bottleneck: 3,
                frame_stack: true}
  - label: MoE-GUIDE, velocities unobserved
    environment: {env: Swimmer-v5}
    moe_guide: {method: moe_guide, demos: "shipped:Swimmer-v5", gap: 5, num_demos: 1, num_experts: 1, bottleneck: 3,
                unobserved_features: [vx, vy, vangle, vjoint1, vjoint2]}
  - label: MoE-GUIDE, velocities unobserved, stacked
    environment: {env: Swimmer-v5}
    moe_guide: {method: moe_guide, demos: "shipped:Swimmer-v5", gap: 5, num_demos: 1, num_experts: 1, bottleneck: 3,
                unobserved_features: [vx, vy, vangle, vjoint1, vjoint2], frame_stack: true}
  - label: MoE-GUIDE, velocities unobserved, stacked, auto size
    environment: {env: Swimmer-v5}
    moe_guide: {method: moe_guide, demos: "shipped:Swimmer-v5", gap: 5, num_demos: 1, num_experts: auto, bottleneck: auto,
                unobserved_features: [vx, vy, vangle, vjoint1, vjoint2], frame_stack: true}
