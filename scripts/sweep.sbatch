#!/bin/bash
# A sweep as a Slurm job array: each array task runs one shard, then one
# dependent job merges them.
#
#   sbatch --array=0-7 scripts/sweep.sbatch datasets/sweeps/basin.toml runs/basin
#   # when all tasks are done:
#   vsphere sweep-merge runs/basin/shard-* --out runs/basin/merged
#
# Each task uses every CPU Slurm gives it (rayon; RAYON_NUM_THREADS follows
# --cpus-per-task); the results do not depend on the thread count.
#SBATCH --job-name=vsphere-sweep
#SBATCH --cpus-per-task=2
#SBATCH --output=%x-%A_%a.out
set -euo pipefail
sweep=${1:?usage: sbatch --array=0-N scripts/sweep.sbatch SWEEP.toml OUT_DIR}
out=${2:?usage: sbatch --array=0-N scripts/sweep.sbatch SWEEP.toml OUT_DIR}
vsphere=${VSPHERE:-target/release/vsphere}
task=${SLURM_ARRAY_TASK_ID:?run this as an array job (sbatch --array=...)}
count=${SLURM_ARRAY_TASK_COUNT:?run this as an array job (sbatch --array=...)}
export RAYON_NUM_THREADS=${SLURM_CPUS_PER_TASK:-1}
"$vsphere" sweep "$sweep" --out "$out/shard-$task" --shard "$task/$count"
