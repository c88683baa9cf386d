#!/bin/bash
# A gpusweep run split into the tasks of a Slurm array: each task computes its shard (gpusweep
# reads SLURM_ARRAY_TASK_ID, SLURM_ARRAY_TASK_MIN and SLURM_ARRAY_TASK_COUNT, so no --shard is
# needed), into a folder of its own; `gpusweep merge` then writes the files of the whole run.
#
#   sbatch --array=0-7 --export=ALL,OUT=$PWD/sweep docs/slurm/gpusweep-array.sbatch
#   gpusweep merge $PWD/sweep/shard-* --out $PWD/sweep/merged
#
# (docs/slurm/submit.sh does both, the merge as a job that waits for the array.)
# A requeued or preempted task continues from its checkpoint: --resume is added when its folder
# holds one, and only the chunks it had not finished are computed again.
#
# Settings, from the environment (sbatch --export):
#   GPUSWEEP       the binary (default: gpusweep on PATH)
#   OUT            the folder that gets one shard-N folder per task (default: ./sweep)
#   GPUSWEEP_ARGS  the run: every option but --out (default: the main sweep)
#SBATCH --job-name=gpusweep
#SBATCH --cpus-per-task=2
#SBATCH --output=gpusweep-%A_%a.out
# On GPU nodes, one GPU per task:
##SBATCH --gres=gpu:1
set -euo pipefail
GPUSWEEP=${GPUSWEEP:-gpusweep}
OUT=${OUT:-$PWD/sweep}
ARGS=${GPUSWEEP_ARGS:---speeds 1700:2500:0.5}
dir="$OUT/shard-${SLURM_ARRAY_TASK_ID:?not a Slurm array task}"
mkdir -p "$OUT"
resume=()
if [ -f "$dir/.gpusweep-parts/key.json" ]; then
    resume=(--resume)
fi
echo "gpusweep-array: task $SLURM_ARRAY_TASK_ID of ${SLURM_ARRAY_TASK_COUNT:-?} (job ${SLURM_ARRAY_JOB_ID:-?}) on $(hostname) into $dir${resume[*]:+, resuming its checkpoint}"
# shellcheck disable=SC2086 # ARGS is a list of options
exec "$GPUSWEEP" $ARGS --out "$dir" --quiet "${resume[@]}"
