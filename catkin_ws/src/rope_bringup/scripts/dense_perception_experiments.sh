#!/usr/bin/env bash
# Reproduces the dense coarse stage (model kind dense, shipped as models/perception_cpu.pt) and
# results/perception's tables for it: data, the two pilots, the training run (resumable: run it
# again after an interruption), export, and the evaluation on fresh test images of both domains
# beside the coarse-to-fine (paper) network and the direct baseline.
#   rosrun rope_bringup dense_perception_experiments.sh   (after source scripts/env.sh; works in the repository root)
set -euo pipefail
cd "$(cd "$(dirname "$(readlink -f "${BASH_SOURCE[0]}")")/../../../.." && pwd)"
cfg=catkin_ws/src/rope_learning_py/config
out=runs/perception_dense
mkdir -p data "$out"
export OMP_WAIT_POLICY=PASSIVE
gen() { rosrun panda_bullet_sim generate_dataset --kind perception --jobs 2 "$@"; }
gen --count 11000 --seed 1 --out data/perception.h5
gen --count 6000 --seed 8001 --domain real --out data/perception_real.h5
# Fresh test sets: seeds never used for training.
gen --count 1000 --seed 7101 --out data/perception_test_fresh.h5
gen --count 1000 --seed 7102 --domain real --out data/perception_test_real.h5
gen --count 1000 --seed 2001 --out data/perception_test.h5  # the older test set (Table I)
# The pilots, one thread each, side by side, the same data and about the same wall-clock time (the
# measured trace pilot had a 5-epoch schedule and was stopped after 3; --epochs 3 anneals over 3).
rosrun rope_learning_py train_perception --config "$cfg/perception_dense_dsnt_pilot.yaml" \
  --data data/perception.h5 --out "$out/dsnt_pilot" --threads 1 &
rosrun rope_learning_py train_perception --config "$cfg/perception_dense_trace_pilot.yaml" \
  --data data/perception.h5 --out "$out/trace_pilot" --threads 1 --epochs 3 &
wait
for pilot in dsnt_pilot trace_pilot; do
  for decoder in place walk; do
    if [ "$pilot" = dsnt_pilot ] && [ "$decoder" = walk ]; then continue; fi
    extra=()
    if [ "$pilot" = trace_pilot ]; then extra=(--trace-decoder "$decoder"); fi
    rosrun rope_learning_py eval_perception --model "$out/$pilot/checkpoint.pt" \
      --data data/perception_00010.h5 --limit 500 --json "${extra[@]}"
  done
done | tee "$out/pilots.jsonl"
# The shipped model: both heads, plain and real-domain renders.
rosrun rope_learning_py train_perception --config "$cfg/perception_dense_cpu.yaml" \
  --data data/perception.h5 --extra-data data/perception_real.h5 --out "$out/dense_cpu" --threads 2
# The decoders on the validation shard (the choice of the shipped config's trace_decoder).
for decoder in place walk dsnt seeded; do
  rosrun rope_learning_py eval_perception --model "$out/dense_cpu/checkpoint.pt" \
    --data data/perception_00010.h5 --trace-decoder "$decoder" --json
done | tee "$out/decoders_validation.jsonl"
# Six more epochs from the 10, Adam 3e-4 annealed again (the validation was still falling).
rosrun rope_learning_py train_perception --config "$cfg/perception_dense_cpu.yaml" \
  --data data/perception.h5 --extra-data data/perception_real.h5 --out "$out/dense_cpu_more" \
  --init "$out/dense_cpu/checkpoint.pt" --epochs 6 --learning-rate 0.0003 --threads 2
rosrun rope_learning_py export_checkpoint --kind perception --model "$out/dense_cpu_more" \
  --out models --name perception_cpu --trace-decoder seeded
for decoder in place walk dsnt seeded; do
  rosrun rope_learning_py eval_perception --model models/perception_cpu.pt \
    --data data/perception_00010.h5 --trace-decoder "$decoder" --json
done > results/perception/validation_decoders_perception_cpu.jsonl
# Table I on the fresh test sets, by self-crossings, beside the other networks.
rosrun rope_learning_py eval_perception --model models/perception_cpu.pt \
  --data data/perception_00010.h5 --json > results/perception/validation_perception_cpu.json
for model in perception_cpu perception_c2f_cpu perception_direct_cpu; do
  for split in fresh real; do
    rosrun rope_learning_py eval_perception --model "models/$model.pt" \
      --data "data/perception_test_$split.h5" --json --out "$out/overlays_${model}_$split" \
      > "results/perception/fresh_${model}_$split.json"
  done
done
for symmetries in 1 8; do
  suffix=""; if [ "$symmetries" = 8 ]; then suffix=_sym8; fi
  rosrun rope_learning_py eval_perception --model models/perception_cpu.pt --data data/perception_test.h5 \
    --symmetries "$symmetries" --json > "results/perception/test_perception_cpu$suffix.json"
done
rosrun rope_learning_py bench_perception --threads 1 --presets cpu --batches 1 --min-seconds 8 \
  --model models/perception_cpu.pt --model models/perception_c2f_cpu.pt \
  --data data/perception_test_fresh.h5 | tee "$out/bench.txt"
