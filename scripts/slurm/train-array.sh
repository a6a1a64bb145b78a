#!/usr/bin/env bash
# One PPO training run (a recipe and a seed) per Slurm array task.
#
#   sbatch --array=0-24 scripts/slurm/train-array.sh model1_loading model2_loading \
#       model2lidar_loading extended_loading model1_unloading model2_unloading
#
# Task k trains recipe k / 5 of the list with seed k % 5 (the five training seeds of
# Table 3) into results/models/<recipe>/seed<seed>/, so the array is 5 x the number of
# recipes long. A finished run (model.ppo written) is left as it is; a task that finds
# its run directory with checkpoints resumes it exactly
# (`train-ppo --resume`), so a preempted or requeued task goes on where it stopped. The
# binary is $TRAIN_PPO, else target/release/train-ppo of the submit directory.
#SBATCH --job-name=train-ppo
#SBATCH --cpus-per-task=1
#SBATCH --output=slurm-train-%A_%a.out
#SBATCH --requeue
set -euo pipefail
seeds=5
if [[ $# -lt 1 ]]; then
    echo "usage: sbatch --array=0-$((seeds - 1)) $0 RECIPE..." >&2
    exit 2
fi
recipes=("$@")
: "${SLURM_ARRAY_TASK_ID:?run this script as a Slurm job array}"
k=$((SLURM_ARRAY_TASK_ID - ${SLURM_ARRAY_TASK_MIN:-0}))
if (( k >= ${#recipes[@]} * seeds )); then
    echo "task $k: only ${#recipes[@]} recipes x $seeds seeds" >&2
    exit 2
fi
recipe=${recipes[k / seeds]}
seed=$((k % seeds))
cd "${SLURM_SUBMIT_DIR:-.}"
bin=${TRAIN_PPO:-target/release/train-ppo}
out=results/models/$recipe/seed$seed
threads=${SLURM_CPUS_PER_TASK:-1}
if [[ -f $out/model.ppo ]]; then
    echo "$out is trained (model.ppo exists)"
    exit 0
fi
if compgen -G "$out/checkpoints/*" > /dev/null; then
    exec "$bin" --resume "$out" --threads "$threads" --quiet
fi
exec "$bin" --recipe "recipes/$recipe.toml" --seed "$seed" --out "$out" --threads "$threads" --quiet
