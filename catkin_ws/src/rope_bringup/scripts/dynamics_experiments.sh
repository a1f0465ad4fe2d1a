#!/usr/bin/env bash
# The dynamics results of results/dynamics, end to end and resumable (every step continues
# where an interrupted run stopped): datasets, the shipped bi-LSTM, the baselines trained the same
# way, the evaluation on held-out sequences, the data-efficiency study and the benchmark.
#
#   rosrun rope_bringup dynamics_experiments.sh [DATA_DIR] [RUN_DIR]
#
# Defaults: DATA_DIR=data, RUN_DIR=runs/dynamics (relative to the repository root). About 2 hours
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

# The recipe: phase 1 with the one-step loss, then the phases named, each from the weights of the
# phase before: rollout (6-step rollouts), rollout20, rollout50 (MSE), rollout50_distance (50-step
# rollouts, the distance loss), rollout50_anneal (the same at a third of the learning rate),
# rollout50_anneal2 (once more, other windows, seed 3) and rollout50_tbptt (50-step rollouts,
# truncated backpropagation). MODEL, the run folder of the last phase,
# the phases, extra flags for every phase; each phase's run folder holds checkpoint.pt,
# checkpoint.png and card.json. One thread each: the bi-LSTM and the baselines train side by side
# (torch's spinning OpenMP threads would otherwise slow both many times over).
phases() {
  local model=$1 out=$2 list=$3
  shift 3
  local last=${list##* }
  rosrun rope_learning_py train_dynamics --config "$CONFIGS/dynamics_cpu.yaml" \
    --architecture "$model" --data "$DATA/dynamics.h5" --out "$RUNS/${model}_one_step" \
    --threads 1 "$@"
  local previous="$RUNS/${model}_one_step" phase
  for phase in $list; do
    local target="$RUNS/${model}_${phase}" config=$phase seed=()
    [[ $phase == "$last" ]] && target=$out
    [[ $phase == rollout50_anneal2 ]] && config=rollout50_anneal seed=(--seed 3)
    rosrun rope_learning_py train_dynamics --config "$CONFIGS/dynamics_cpu_${config}.yaml" \
      --architecture "$model" --init "$previous/checkpoint.pt" --data "$DATA/dynamics.h5" \
      --out "$target" --threads 1 "${seed[@]}" "$@"
    previous=$target
  done
}
export OMP_WAIT_POLICY=PASSIVE

# The bi-LSTM goes from the 20-step phase to 50-step rollouts with the distance loss at 1e-4:
# with their MSE at 5e-4 (rollout50) its loss grew from 110 to 3 358 cm^2 in 3 epochs, and the
# distance loss at 3e-4 (rollout50_distance) left it worse than the 20-step phase (models/
# dynamics_cpu.md). Then the same at 3e-4 with truncated backpropagation (rollout50_tbptt:
# gradients back 10 steps at most), which cut the runaway rollouts.
step "bi-LSTM, cpu preset (the shipped model), beside the MLP and then the graph network"
phases bilstm "$RUNS/bilstm" "rollout rollout20 rollout50_anneal rollout50_tbptt" \
  > "$RUNS/bilstm.log" 2>&1 &
bilstm_pid=$!
phases mlp "$RUNS/mlp" "rollout rollout20 rollout50 rollout50_distance"
# The graph network: phases 1 and 2, 3 epochs of 250 steps each (its steps cost 3 times more).
phases chain_graph "$RUNS/chain_graph" rollout --epochs 3 --steps-per-epoch 250
wait "$bilstm_pid" || { echo "the bi-LSTM's phases failed: $RUNS/bilstm.log" >&2; exit 1; }
rosrun rope_learning_py export_checkpoint --kind dynamics --model "$RUNS/bilstm" --out models \
  --name dynamics_cpu

step "evaluation on the held-out sequences, horizon 50 (the plot without the phase-1 model, which diverges)"
rosrun rope_learning_py eval_dynamics --model bilstm=models/dynamics_cpu.pt \
  --model "bilstm_rollout6=$RUNS/bilstm_rollout/checkpoint.pt" \
  --model "bilstm_rollout20=$RUNS/bilstm_rollout20/checkpoint.pt" --model "mlp=$RUNS/mlp/checkpoint.pt" \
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
