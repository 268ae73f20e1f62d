#!/usr/bin/env bash
# Regenerates the demonstrations shipped in rllib_moeguide/demos/data (open-loop oscillator experts; SAC experts' rollouts;
# the point mazes' waypoint planner).
#   bash ci/make_shipped_demos.sh [SEARCH_SECONDS]
#   MAZES_ONLY=1 bash ci/make_shipped_demos.sh      # only 0): the mazes (seconds, no search)
# 0) records 10 episodes (seed 0) of the waypoint planner in each point maze (rllib_moeguide/PointMaze_*-v0);
# 1) searches oscillator parameters for Hopper, Walker2d, HalfCheetah, Ant (SEARCH_SECONDS each, default 150);
# 2) records the paper's demo counts: Swimmer 1, Hopper 4, Walker2d 10, HalfCheetah 10, Ant 10 episodes (seed 0);
# 3) with EXPERTS=DIR: the "sac" tier from every DIR/<stem>_sac (trained by ci/train_expert.py): its best/ snapshot
#    (best deterministic evaluation), else its latest checkpoint; same counts, deterministic actions.
#    STOCHASTIC="Ant" samples actions for those envs instead, from the latest checkpoint (best/ is chosen by
#    deterministic evaluation), for experts whose deterministic policy is worse than the one they trained.
#    SKIP_OPEN_LOOP=1 skips 1) and 2). ENVS="Ant Walker2d" limits every step to those envs.
set -euo pipefail
cd "$(dirname "$0")/.."
py=${PYTHON:-.venv/bin/python}
budget=${1:-150}
envs=${ENVS:-"Hopper Walker2d HalfCheetah Ant"}
data=rllib_moeguide/demos/data
mkdir -p "$data/oscillators"
declare -A episodes=([Swimmer]=1 [Hopper]=4 [Walker2d]=10 [HalfCheetah]=10 [Ant]=10)
for maze in UMaze Medium Large; do
    stem=pointmaze_$(echo "$maze" | tr '[:upper:]' '[:lower:]')
    "$py" -m rllib_moeguide.demos generate --env "rllib_moeguide/PointMaze_$maze-v0" --source planner --episodes 10 --seed 0 \
        --out "$data/${stem}_planner.npz" --force
done
[ -n "${MAZES_ONLY:-}" ] && exit 0
if [ -n "${EXPERTS:-}" ]; then
    for env in ${ENVS:-Swimmer Hopper Walker2d HalfCheetah Ant}; do
        stem=$(echo "$env" | tr '[:upper:]' '[:lower:]')
        checkpoint="$EXPERTS/${stem}_sac/best"
        mode=()
        if [[ " ${STOCHASTIC:-} " == *" $env "* ]]; then
            checkpoint="$EXPERTS/${stem}_sac/checkpoint"
            mode=(--stochastic)
        fi
        [ -d "$checkpoint" ] || checkpoint="$EXPERTS/${stem}_sac/checkpoint"
        [ -d "$checkpoint" ] || continue
        "$py" -m rllib_moeguide.demos generate --env "$env-v5" --source "policy:$checkpoint" "${mode[@]}" \
            --episodes "${episodes[$env]}" --seed 0 --out "$data/${stem}_sac.npz" --force
    done
fi
[ -n "${SKIP_OPEN_LOOP:-}" ] && exit 0
for env in $envs; do
    [ "$env" = Swimmer ] && continue  # Swimmer's oscillator is the paper's (no search)
    stem=$(echo "$env" | tr '[:upper:]' '[:lower:]')
    objective=return
    [ "$env" = Ant ] && objective=forward  # Ant's control cost makes falling at once return-optimal
    "$py" -m rllib_moeguide.demos search --env "$env-v5" --budget "$budget" --objective "$objective" --seed 0 \
        --out "$data/oscillators/$stem.json"
done
for env in ${ENVS:-Swimmer Hopper Walker2d HalfCheetah Ant}; do
    stem=$(echo "$env" | tr '[:upper:]' '[:lower:]')
    "$py" -m rllib_moeguide.demos generate --env "$env-v5" --source open-loop --episodes "${episodes[$env]}" --seed 0 \
        --out "$data/${stem}_open_loop.npz" --force
done
# 4) Swimmer's imperfect tier (the ablations' imperfect expert): the oscillator closest to half the open-loop tier's
#    return (346.2 -> target 173), 8 generations (reproducible), then one episode of it.
if [[ " ${ENVS:-Swimmer} " == *" Swimmer "* ]]; then
    "$py" -m rllib_moeguide.demos search --env Swimmer-v5 --target-return 173 --generations 8 --budget 900 --seed 0 \
        --out "$data/oscillators/swimmer_open_loop_half.json"
    "$py" -m rllib_moeguide.demos generate --env Swimmer-v5 --source "open-loop:$data/oscillators/swimmer_open_loop_half.json" \
        --episodes 1 --seed 0 --out "$data/swimmer_open_loop_half.npz" --force
fi
