#!/bin/bash
# Submits a gpusweep run as a Slurm array of TASKS shards and a merge job that runs once every
# task has succeeded:  docs/slurm/submit.sh TASKS OUT [gpusweep options but --out]
# e.g.  docs/slurm/submit.sh 8 $PWD/sweep --speeds 1700:2500:0.5 --backend gpu
set -euo pipefail
here=$(cd "$(dirname "$0")" && pwd)
tasks=${1:?usage: submit.sh TASKS OUT [options]}
out=${2:?usage: submit.sh TASKS OUT [options]}
shift 2
args=${*:---speeds 1700:2500:0.5}
gpusweep=${GPUSWEEP:-gpusweep}
mkdir -p "$out"
array=$(sbatch --parsable --array=0-$((tasks - 1)) --chdir="$out" --export=ALL,GPUSWEEP="$gpusweep",OUT="$out",GPUSWEEP_ARGS="$args" "$here/gpusweep-array.sbatch")
shards=$(for i in $(seq 0 $((tasks - 1))); do printf '%s ' "$out/shard-$i"; done)
merge=$(sbatch --parsable --dependency=afterok:"$array" --chdir="$out" --job-name=gpusweep-merge --output=gpusweep-merge-%j.out \
    --wrap="$gpusweep merge $shards --out $out/merged")
echo "array job $array ($tasks tasks), merge job $merge: the run's files will be in $out/merged"
