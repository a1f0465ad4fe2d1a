#!/usr/bin/env bash
# Reproduces the shipped perception models and results/perception's tables: data, training (resumable:
# run it again after an interruption), evaluation on fresh test images.
#   rosrun rope_bringup perception_experiments.sh   (after source scripts/env.sh; works in the repository root)
set -euo pipefail
cd "$(cd "$(dirname "$(readlink -f "${BASH_SOURCE[0]}")")/../../../.." && pwd)"
cfg=catkin_ws/src/rope_learning_py/config
mkdir -p data runs/perception
rosrun panda_bullet_sim generate_dataset --kind perception --count 11000 --seed 1 --out data/perception.h5 --jobs 2
rosrun panda_bullet_sim generate_dataset --kind perception --count 1000 --seed 2001 --out data/perception_test.h5 --jobs 2
for model in perception_cpu perception_direct_cpu; do
  rosrun rope_learning_py train_perception --config "$cfg/$model.yaml" --data data/perception.h5 \
    --out "runs/perception/$model" --threads 2
done
# Phase 2 of the coarse-to-fine model (measured, not shipped): the refinement steps also trained
# from perturbed true chains.
rosrun rope_learning_py train_perception --config "$cfg/perception_cpu_teacher.yaml" \
  --data data/perception.h5 --init runs/perception/perception_cpu/checkpoint.pt \
  --out runs/perception/perception_cpu_teacher --threads 2
# The second round of pilots' settings for 18 epochs (measured, not shipped).
rosrun rope_learning_py train_perception --config "$cfg/perception_cpu_aux.yaml" \
  --data data/perception.h5 --out runs/perception/perception_cpu_aux --threads 2
# The coarse-to-fine network ships as perception_c2f_cpu (perception_cpu is the dense coarse stage,
# dense_perception_experiments.sh).
rosrun rope_learning_py export_checkpoint --kind perception --model runs/perception/perception_cpu \
  --out models --name perception_c2f_cpu
rosrun rope_learning_py export_checkpoint --kind perception --model runs/perception/perception_direct_cpu \
  --out models --name perception_direct_cpu
for model in perception_c2f_cpu perception_direct_cpu; do
  for split in train test; do
    if [ "$split" = train ]; then data=data/perception_00000.h5; else data=data/perception_test.h5; fi
    rosrun rope_learning_py eval_perception --model "models/$model.pt" --data "$data" \
      --json --out "runs/perception/overlays_${model}_$split" | tee "runs/perception/eval_${model}_$split.json"
  done
done
mkdir -p runs/perception/teacher
rosrun rope_learning_py eval_tracking --model phase1=models/perception_c2f_cpu.pt \
  --model phase2=runs/perception/perception_cpu_teacher/checkpoint.pt --data data/perception_test.h5 \
  --errors-m 0 0.02 0.04 0.06 0.08 0.12 --out runs/perception/teacher \
  | tee runs/perception/teacher/tracking.txt
for passes in 1 2 3; do
  rosrun rope_learning_py eval_perception --model runs/perception/perception_cpu_teacher/checkpoint.pt \
    --data data/perception_test.h5 --refine-passes "$passes" --json
done | tee runs/perception/teacher/eval_passes.jsonl
mkdir -p runs/perception/aux_eval
for symmetries in 1 8; do
  rosrun rope_learning_py eval_perception --model runs/perception/perception_cpu_aux/checkpoint.pt \
    --data data/perception_test.h5 --symmetries "$symmetries" --json
done | tee runs/perception/aux_eval/test.jsonl
rosrun rope_learning_py eval_perception --model runs/perception/perception_cpu_aux/checkpoint.pt \
  --data data/perception_00000.h5 --json | tee runs/perception/aux_eval/train.json
rosrun rope_learning_py bench_perception --threads 1 --presets cpu --batches 1 --min-seconds 6 \
  --model runs/perception/perception_cpu_aux/checkpoint.pt --model models/perception_c2f_cpu.pt \
  | tee runs/perception/aux_eval/bench.txt
rosrun rope_learning_py bench_perception --json | tee runs/perception/bench.json
