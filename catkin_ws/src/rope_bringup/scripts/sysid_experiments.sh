#!/usr/bin/env bash
# The system-identification results of results/sysid, end to end and resumable (every step goes
# on where an interrupted run stopped): recordings of a rope whose parameters the tool is not told,
# identify_sim_params on them (true states, noisy states, trial rosbags with true and estimated
# states), and what a dynamics model trained on the identified parameters gains on the recorded
# rope's motion over one trained on the defaults.
#
#   rosrun rope_bringup sysid_experiments.sh [RUN_DIR]
#
# Default RUN_DIR=runs/sysid (relative to the repository root). About 6 hours on 2 CPU cores,
# most of it the bag identifications along the arm's paths.
# SYSID_PARTS picks parts (default "recordings true noisy bags loop"; "loop" needs "true");
# SYSID_BAG_STATES=true leaves out the identification from the bags' estimated states.
set -euo pipefail
ROOT="$(cd "$(dirname "$(readlink -f "${BASH_SOURCE[0]}")")/../../../.." && pwd)"
cd "$ROOT"
RUNS="${1:-runs/sysid}"
CONFIGS=catkin_ws/src/rope_learning_py/config
mkdir -p "$RUNS"
step() { printf '\n[sysid_experiments] %s\n' "$*"; }
PARTS=" ${SYSID_PARTS:-recordings true noisy bags loop} "
part() { [[ "$PARTS" == *" $1 "* ]]; }

# The rope the tool is not told about: three times as stiff, less friction, half the damping.
HIDDEN=(bending_stiffness_nm2=0.0015 friction_coefficient=0.3 damping_per_s=5)
SET=()
REFERENCE=()
for kv in "${HIDDEN[@]}"; do
  SET+=(--set "$kv")
  REFERENCE+=(--reference "$kv")
done
REFERENCE+=(--reference linear_density_kg_per_m=0.1 --reference radius_m=0.006)

if part recordings; then
step "recordings of the hidden rope: 10 x 10 drags to identify from (seed 31001), 60 x 30 to test on (seed 31002)"
rosrun panda_bullet_sim generate_dataset --kind dynamics --count 10 --steps 10 --no-images \
  --jobs 2 --seed 31001 --out "$RUNS/hidden.h5" "${SET[@]}"
rosrun panda_bullet_sim generate_dataset --kind dynamics --count 60 --steps 30 --no-images \
  --jobs 2 --seed 31002 --out "$RUNS/hidden_test.h5" "${SET[@]}"
fi

if part true; then
step "identify from true states (100 actions, 5 keys)"
rosrun rope_learning_py identify_sim_params --data "$RUNS/hidden.h5" --out "$RUNS/true_states" \
  "${REFERENCE[@]}" | tee "$RUNS/true_states.txt"
fi

if part noisy; then
step "identify from noisy states (smooth noise of 3 and 10 mm RMS per point), measured on the clean recording"
for noise in "3 0.003" "10 0.01"; do
  read -r noise_mm noise_m <<<"$noise"
  rosrun rope_learning_py identify_sim_params --data "$RUNS/hidden.h5" \
    --out "$RUNS/noisy_${noise_mm}mm" --state-noise-m "$noise_m" \
    --evaluate-data "$RUNS/hidden.h5" --scan 0 "${REFERENCE[@]}" | tee "$RUNS/noisy_${noise_mm}mm.txt"
done
fi

if part bags; then
step "trial rosbags from a stack whose simulator has the hidden parameters (with the arm's paths)"
python - "$RUNS/stack_hidden.yaml" "${HIDDEN[@]}" <<'PY'
import sys, yaml
config = yaml.safe_load(open("catkin_ws/src/rope_bringup/config/stack.yaml"))
config["sim_node"]["rope_overrides"] = sys.argv[2:]
open(sys.argv[1], "w").write(yaml.safe_dump(config, sort_keys=False))
PY
trials=()
# Pairs whose settled ropes lie inside the workspace with the hidden parameters.
for pair in "11 22" "12 23" "14 26"; do
  read -r start goal <<<"$pair"
  bag="$RUNS/bags/trial_$start.bag"
  [ -f "$bag" ] || trials+=("scripts/run_trial --start-seed $start --goal-seed $goal --steps 40 --bag $bag --quiet")
done
mkdir -p "$RUNS/bags"
if [ ${#trials[@]} -gt 0 ]; then
  script=$(printf '%s && ' "${trials[@]}")
  scripts/start_stack --config "$RUNS/stack_hidden.yaml" --run-dir "$RUNS/stack" -- \
    bash -c "${script% && }"
fi
# Along the TCP paths the arm took (/executor/action), and as the generator's scripted drags.
for replay in path scripted; do
  rosrun rope_learning_py identify_sim_params --bag "$RUNS"/bags/trial_*.bag --states true \
    --replay "$replay" --out "$RUNS/bag_true_$replay" --scan 0 "${REFERENCE[@]}" |
    tee "$RUNS/bag_true_$replay.txt"
done
if [[ "${SYSID_BAG_STATES:-true estimated}" == *estimated* ]]; then
  rosrun rope_learning_py identify_sim_params --bag "$RUNS"/bags/trial_*.bag --states estimated \
    --replay path --evaluate-states true --out "$RUNS/bag_estimated" --scan 0 "${REFERENCE[@]}" |
    tee "$RUNS/bag_estimated.txt"
fi
fi

if part loop; then
step "the loop closed: dynamics data with the identified, the default and the hidden parameters (seed 32001)"
for world in identified default hidden; do
  case $world in
    identified) params=(--params "$RUNS/true_states/params.yaml") ;;
    default) params=() ;;
    hidden) params=("${SET[@]}") ;;
  esac
  rosrun panda_bullet_sim generate_dataset --kind dynamics --count 300 --steps 30 --no-images \
    --jobs 2 --seed 32001 --out "$RUNS/dynamics_$world.h5" "${params[@]}"
done
export OMP_WAIT_POLICY=PASSIVE
train() {
  local world=$1
  rosrun rope_learning_py train_dynamics --config "$CONFIGS/dynamics_cpu.yaml" \
    --data "$RUNS/dynamics_$world.h5" --out "$RUNS/bilstm_${world}_one_step" --epochs 20 \
    --batch-size 128 --threads 1 --quiet
  rosrun rope_learning_py train_dynamics --config "$CONFIGS/dynamics_cpu_rollout.yaml" \
    --init "$RUNS/bilstm_${world}_one_step/checkpoint.pt" --data "$RUNS/dynamics_$world.h5" \
    --out "$RUNS/bilstm_$world" --epochs 4 --steps-per-epoch 150 --threads 1 --quiet
}
step "a small bi-LSTM on each (20 one-step epochs, 4 x 150 steps of 6-step rollouts), two at a time"
train identified > "$RUNS/train_identified.log" 2>&1 &
pid=$!
train default > "$RUNS/train_default.log" 2>&1
wait "$pid" || { echo "training on the identified parameters failed: $RUNS/train_identified.log" >&2; exit 1; }
train hidden > "$RUNS/train_hidden.log" 2>&1

step "on the hidden rope's motion (60 held-out sequences, 30 actions each)"
rosrun rope_learning_py eval_dynamics --model "identified=$RUNS/bilstm_identified/checkpoint.pt" \
  --model "default=$RUNS/bilstm_default/checkpoint.pt" \
  --model "hidden=$RUNS/bilstm_hidden/checkpoint.pt" \
  --data "$RUNS/hidden_test.h5" --horizon 30 --out "$RUNS/eval_loop" | tee "$RUNS/eval_loop.txt"
fi
