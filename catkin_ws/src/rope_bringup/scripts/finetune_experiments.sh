#!/usr/bin/env bash
# Reproduces the finetuning ablation (paper Fig. 4), the threshold sweep (Appendix VI-B), the photo
# experiment and models/perception_real_cpu.pt: data, the appearance-augmented pretraining,
# finetuning (resumable: run it again after an interruption), evaluation.
#   rosrun rope_bringup finetune_experiments.sh   (after source scripts/env.sh; works in the repository root)
# Two finetuning runs go side by side, one thread each.
set -euo pipefail
cd "$(cd "$(dirname "$(readlink -f "${BASH_SOURCE[0]}")")/../../../.." && pwd)"
cfg=catkin_ws/src/rope_learning_py/config
runs=runs/finetune
photos=${PHOTOS:-../shared/data/real_ropes_mbest_s1}
mkdir -p data/finetune "$runs" runs/perception
gen() { [ -e "$2" ] || rosrun panda_bullet_sim generate_dataset --kind dynamics --domain real --steps 20 --count "$1" --shard-size "$1" --seed "$3" --out "$2"; }
gen 60 data/finetune/real_sequences_train.h5 5001
gen 12 data/finetune/real_sequences_test.h5 6001
gen 6 data/finetune/real_sequences_val.h5 6501
# Pretraining: models/perception_c2f_cpu.pt continued on the plain renders with the appearance
# augmentation (no real-domain image, no label from it).
rosrun rope_learning_py train_perception --config "$cfg/perception_cpu.yaml" --data data/perception.h5 \
  --out runs/perception/perception_cpu_appearance --init models/perception_c2f_cpu.pt \
  --appearance --appearance-basic --epochs 5 --learning-rate 0.0003 --threads 2
pre=runs/perception/perception_cpu_appearance/checkpoint.pt
ft() {  # name, extra finetune_perception arguments
  local name=$1; shift
  rosrun rope_learning_py finetune_perception --config "$cfg/finetune_cpu.yaml" --model "$pre" \
    --out "$runs/$name" --threads 1 --quiet "$@" > "$runs/$name.log" 2>&1
}
seq=(--sequences data/finetune/real_sequences_train.h5 --limit-sequences 30 --validation data/finetune/real_sequences_val.h5)
# The ablation from $pre into $runs (rope_bringup's finetune_ablation: every variant an independent
# job, two side by side, then one evaluation of every model on the test sequences). Arguments,
# optional: one more variant, LABEL FILE ARGS... (finetuned into $runs/FILE/, shown as LABEL).
ablation() {
  if [ $# -gt 0 ]; then
    rosrun rope_bringup finetune_ablation --pretrained "$pre" --runs "$runs" --variant "$2" --label "$1" -- "${@:3}"
  fi
  rosrun rope_bringup finetune_ablation --pretrained "$pre" --runs "$runs" --all --jobs 2
}
ablation
# Photos: finetuned on four of every five, evaluated on the fifth; beside it, the shipped model:
# the real-domain sequences and all 70 photos.
ft photos_train --photos "$photos" --photo-split train --mode curriculum --epochs 12 --pairs-per-batch 12 &
ft perception_real_cpu --sequences data/finetune/real_sequences_train.h5 --photos "$photos" --photo-split all &
wait
rosrun rope_learning_py eval_photo_perception --photos "$photos" --split heldout --refine --out "$runs/photos_eval" \
  --model "pretrained=$pre" --model "finetuned=$runs/photos_train/checkpoint.pt" \
  --model "shipped=$runs/perception_real_cpu/checkpoint.pt" --json | tee "$runs/photos_eval.json"
rosrun rope_learning_py export_checkpoint --kind perception --model "$runs/perception_real_cpu" \
  --out models --name perception_real_cpu
# The ablation again from twice as long a pretraining (10 epochs, cosine over the 10), with a
# variant rendering the loss at sigma 4 px: runs/finetune_e10/, results/finetuning's second table.
pre=runs/perception/perception_cpu_appearance_e10/checkpoint.pt
runs=runs/finetune_e10
mkdir -p "$runs"
rosrun rope_learning_py train_perception --config "$cfg/perception_cpu.yaml" --data data/perception.h5 \
  --out "$(dirname "$pre")" --init models/perception_c2f_cpu.pt \
  --appearance --appearance-basic --epochs 10 --learning-rate 0.0003 --threads 2
ablation sigma4 temporal_sigma4 --sigma-px 4
# Which factor of the real domain the pretraining fails on: the test sequences again (seed 6001,
# the same states) with one factor hidden at a time, and all of them; runs/finetune_factors/.
mkdir -p data/finetune/factors runs/finetune_factors
factors=(arm distractors texture colours light shadow noise)
data=(--data real=data/finetune/real_sequences_test.h5)
for f in "${factors[@]}" all; do
  list=$f; [ "$f" = all ] && list=$(IFS=,; echo "${factors[*]}")
  file=data/finetune/factors/test_without_$f.h5
  [ -e "$file" ] || rosrun panda_bullet_sim generate_dataset --kind dynamics --domain real --steps 20 --count 12 --shard-size 12 --seed 6001 --real-without "$list" --out "$file"
  data+=(--data "without_$f=$file")
done
# The pretraining that answers it: 4 more epochs from the 10-epoch model with the augmentation's
# independent rope and table colours and the wide arm, then the ablation from it (runs/finetune_colours/).
pre=runs/perception/perception_cpu_colours/checkpoint.pt
rosrun rope_learning_py train_perception --config "$cfg/perception_cpu.yaml" --data data/perception.h5 \
  --out "$(dirname "$pre")" --init runs/perception/perception_cpu_appearance_e10/checkpoint.pt \
  --appearance --epochs 4 --learning-rate 0.00015 --threads 2
rosrun rope_learning_py eval_factors "${data[@]}" --model plain=models/perception_c2f_cpu.pt \
  --model appearance_e10=runs/perception/perception_cpu_appearance_e10/checkpoint.pt --model colours=$pre \
  --out runs/finetune_factors --json | tee runs/finetune_factors/eval.json
runs=runs/finetune_colours
mkdir -p "$runs"
ablation sigma4 temporal_sigma4 --sigma-px 4
# Two of its variants again with the pretrained batch-norm statistics kept (--freeze-batch-norm):
# runs/finetune_colours_frozen/.
runs=runs/finetune_colours_frozen
mkdir -p "$runs"
ft curriculum_temporal "${seq[@]}" --freeze-batch-norm & ft temporal_sigma4 "${seq[@]}" --sigma-px 4 --freeze-batch-norm & wait
rosrun rope_learning_py eval_finetune --data data/finetune/real_sequences_test.h5 --out "$runs/eval" --model "pretrained=$pre" \
  --model "curriculum_temporal=$runs/curriculum_temporal/checkpoint.pt" --model "sigma4=$runs/temporal_sigma4/checkpoint.pt" --json | tee "$runs/eval.json"
# Where the image loss's nearest minimum lies: three of the recoloured ablation's models with their
# predictions also refined by refine_image (rows NAME+refine): runs/finetune_colours/eval_refine/.
runs=runs/finetune_colours
rosrun rope_learning_py eval_finetune --data data/finetune/real_sequences_test.h5 --out "$runs/eval_refine" --model "pretrained=$pre" \
  --model "curriculum_temporal=$runs/curriculum_temporal/checkpoint.pt" --model "sigma4=$runs/temporal_sigma4/checkpoint.pt" --refine --json | tee "$runs/eval_refine.json"
