#!/usr/bin/env bash
# The dynamics results of results/dynamics, end to end and resumable (every step continues
# where an interrupted run stopped): datasets, the shipped bi-LSTM, the baselines trained the same
# way, the evaluation on held-out sequences, the data-efficiency study and the benchmark.
#
#   rosrun rope_bringup dynamics_experiments.sh [DATA_DIR] [RUN_DIR]
#
# Defaults: DATA_DIR=data, RUN_DIR=runs/dynamics (relative to the repository root). About 3.5 hours
# on 2 CPU cores. The shipped model is written to models/dynamics_cpu.pt.
set -euo pipefail
ROOT="$(cd "$(dirname "$(readlink -f "${BASH_SOURCE[0]}")")/../../../.." && pwd)"
cd "$ROOT"
DATA="${1:-data}"
RUNS="${2:-runs/dynamics}"
CONFIGS=catkin_ws/src/rope_learning_py/config
mkdir -p "$DATA" "$RUNS"
step() { printf '\n[dynamics_experiments] %s\n' "$*"; }

step "datasets: 3 000 training sequences (seed 1) and 300 held-out ones (seed 1001), 100 actions each"
rosrun panda_bullet_sim generate_dataset --kind dynamics --count 3000 --steps 100 --no-images \
  --jobs 2 --seed 1 --out "$DATA/dynamics.h5"
rosrun panda_bullet_sim generate_dataset --kind dynamics --count 300 --steps 100 --no-images \
  --jobs 2 --seed 1001 --out "$DATA/dynamics_test.h5"

# The recipe: phase 1 with the one-step loss, phase 2 with the 6-step rollout loss, phases 3a and
# 3b with 20- and then 50-step rollouts, 3c with 50-step rollouts and the distance loss, 3d and 3e
# the same at a third of the learning rate (3e on other windows, seed 3), each from the weights of
# the phase before. MODEL, the run folder of the last phase, the last phase and extra flags for
# every phase; each phase's run folder holds checkpoint.pt, checkpoint.png and card.json.
phases() {
  local model=$1 out=$2 last=$3
  shift 3
  rosrun rope_learning_py train_dynamics --config "$CONFIGS/dynamics_cpu.yaml" \
    --architecture "$model" --data "$DATA/dynamics.h5" --out "$RUNS/${model}_one_step" "$@"
  local previous="$RUNS/${model}_one_step" phase
  for phase in rollout rollout20 rollout50 rollout50_distance rollout50_anneal rollout50_anneal2; do
    local target="$RUNS/${model}_${phase}" config=$phase seed=()
    [[ $phase == "$last" ]] && target=$out
    [[ $phase == rollout50_anneal2 ]] && config=rollout50_anneal seed=(--seed 3)
    rosrun rope_learning_py train_dynamics --config "$CONFIGS/dynamics_cpu_${config}.yaml" \
      --architecture "$model" --init "$previous/checkpoint.pt" --data "$DATA/dynamics.h5" \
      --out "$target" "${seed[@]}" "$@"
    previous=$target
    [[ $phase == "$last" ]] && break
  done
}

step "bi-LSTM, cpu preset (the shipped model), all phases"
phases bilstm "$RUNS/bilstm" rollout50_anneal2
rosrun rope_learning_py export_checkpoint --kind dynamics --model "$RUNS/bilstm" --out models \
  --name dynamics_cpu
step "MLP baseline, the same recipe to phase 3c"
phases mlp "$RUNS/mlp" rollout50_distance
step "graph-network baseline: phases 1 and 2, 3 epochs of 250 steps each (its steps cost 3 times more)"
phases chain_graph "$RUNS/chain_graph" rollout --epochs 3 --steps-per-epoch 250

step "evaluation on the held-out sequences, horizon 50 (the plot without the phase-1 model, which diverges)"
rosrun rope_learning_py eval_dynamics --model bilstm=models/dynamics_cpu.pt \
  --model "bilstm_rollout6=$RUNS/bilstm_rollout/checkpoint.pt" --model "mlp=$RUNS/mlp/checkpoint.pt" \
  --model "mlp_rollout6=$RUNS/mlp_rollout/checkpoint.pt" \
  --model "chain_graph=$RUNS/chain_graph/checkpoint.pt" \
  --data "$DATA/dynamics_test.h5" --horizon 50 --out "$RUNS/eval_h50" | tee "$RUNS/eval_h50.txt"
rosrun rope_learning_py eval_dynamics --model "bilstm_one_step=$RUNS/bilstm_one_step/checkpoint.pt" \
  --no-identity --data "$DATA/dynamics_test.h5" --horizon 50 --out "$RUNS/eval_h50_one_step" \
  | tee "$RUNS/eval_h50_one_step.txt"

step "data efficiency: bi-LSTM and MLP on 1, 3, 10, 30, 100 % of the training sequences"
rosrun rope_learning_py dynamics_data_efficiency --data "$DATA/dynamics.h5" \
  --test "$DATA/dynamics_test.h5" --out "$RUNS/data_efficiency" --epochs 3 --steps-per-epoch 300

step "benchmark: network against simulator, and the planner's K = 990, T = 10 request"
rosrun rope_learning_py bench_dynamics --model models/dynamics_cpu.pt --preset paper \
  | tee "$RUNS/bench.txt"
