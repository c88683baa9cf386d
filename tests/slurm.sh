#!/bin/bash
# A real single-node Slurm on localhost (Debian's slurm-wlm and munge), a 3-task array of
# docs/slurm/gpusweep-array.sbatch submitted with `sbatch --wait`, the shards merged, and the
# merged files compared with an unsharded run byte for byte (run.json but for its timing).
#
#   bash tests/slurm.sh            (root: installs the packages when missing; CI runs it)
#
# Every Slurm and munge file lives in a temporary folder (SLURM_CONF points there), so a real
# cluster's configuration is never touched. Prints a transcript; exits non-zero on a failure.
set -euo pipefail
cd "$(dirname "$0")/.."
repo=$PWD

if [ "$(id -u)" != 0 ]; then
    echo "NOTICE: tests/slurm.sh skipped: it runs slurmctld, slurmd and munged as root" >&2
    [ "${CI:-}" = true ] && exit 1
    exit 0
fi
if ! command -v slurmctld >/dev/null || ! command -v munged >/dev/null; then
    echo "== installing slurm-wlm and munge"
    export DEBIAN_FRONTEND=noninteractive
    apt-get install -y -qq slurm-wlm munge >/dev/null || { apt-get update -qq && apt-get install -y -qq slurm-wlm munge >/dev/null; }
fi
cargo build --release --locked --quiet
bin=$(realpath "${CARGO_TARGET_DIR:-$repo/target}")/release/gpusweep

work=$(mktemp -d /tmp/gpusweep-slurm.XXXXXX)
chmod 755 "$work"
host=$(hostname -s)
pids=()
cleanup() {
    # The daemons this script started, by the pids they wrote, then their folder.
    for f in "$work/slurmctld.pid" "$work/slurmd.pid" "$work/munged.pid"; do
        [ -f "$f" ] && pids+=("$(cat "$f")")
    done
    [ ${#pids[@]} -gt 0 ] && kill "${pids[@]}" 2>/dev/null || true
    for _ in $(seq 1 20); do
        alive=0
        for p in "${pids[@]}"; do kill -0 "$p" 2>/dev/null && alive=1; done
        [ $alive = 0 ] && break
        sleep 0.5
    done
    rm -rf "$work"
}
trap cleanup EXIT

echo "== munge (key and socket in $work)"
mkdir -p "$work/munge"
chmod 700 "$work/munge"
dd if=/dev/urandom of="$work/munge/munge.key" bs=1024 count=1 status=none
chmod 400 "$work/munge/munge.key"
munged --force --key-file="$work/munge/munge.key" --socket="$work/munge/munge.socket" \
    --pid-file="$work/munged.pid" --log-file="$work/munge/munged.log" --seed-file="$work/munge/munged.seed"
munge --socket="$work/munge/munge.socket" -n | unmunge --socket="$work/munge/munge.socket" | grep -q "STATUS: *Success" \
    && echo "munge: a credential round-trips"

echo "== slurm.conf (node $host, $(nproc) CPUs)"
mkdir -p "$work/spool/ctld" "$work/spool/d"
mem=$(awk '/MemTotal/ {print int($2 / 1024 / 2)}' /proc/meminfo)
cat > "$work/slurm.conf" <<CONF
ClusterName=gpusweep-test
SlurmctldHost=$host
SlurmUser=root
AuthType=auth/munge
CredType=cred/munge
AuthInfo=socket=$work/munge/munge.socket
MpiDefault=none
ProctrackType=proctrack/linuxproc
TaskPlugin=task/none
SwitchType=switch/none
JobAcctGatherType=jobacct_gather/none
AccountingStorageType=accounting_storage/none
SelectType=select/cons_tres
SelectTypeParameters=CR_Core
ReturnToService=2
StateSaveLocation=$work/spool/ctld
SlurmdSpoolDir=$work/spool/d
SlurmctldPidFile=$work/slurmctld.pid
SlurmdPidFile=$work/slurmd.pid
SlurmctldLogFile=$work/slurmctld.log
SlurmdLogFile=$work/slurmd.log
SlurmctldPort=16817
SlurmdPort=16818
NodeName=$host CPUs=$(nproc) RealMemory=$mem State=UNKNOWN
PartitionName=test Nodes=$host Default=YES MaxTime=INFINITE State=UP
CONF
export SLURM_CONF=$work/slurm.conf
slurmctld
slurmd
for _ in $(seq 1 60); do
    state=$(sinfo -h -N -o %t 2>/dev/null | head -1 || true)
    [ "$state" = idle ] && break
    sleep 1
done
sbatch --version
sinfo
[ "$state" = idle ] || { echo "slurmd never became idle (state '$state')"; tail -n 20 "$work/slurmctld.log" "$work/slurmd.log"; exit 1; }

args="--speeds 2000:2060:5 --ics random:2:seed=4:box=x_p=-2e-5..2e-5 --transient-revs 60 --record-revs 30 --lyapunov-revs 20 --lyapunov-max-revs 20 --backend cpu"
echo "== sbatch --wait --array=0-2 docs/slurm/gpusweep-array.sbatch"
cd "$work"
sbatch --wait --array=0-2 --chdir="$work" --cpus-per-task=1 \
    --export=ALL,GPUSWEEP="$bin",OUT="$work/sweep",GPUSWEEP_ARGS="$args" "$repo/docs/slurm/gpusweep-array.sbatch"
sacct_or_logs=$(ls "$work"/gpusweep-*.out)
for f in $sacct_or_logs; do echo "-- $f"; cat "$f"; done
for d in "$work"/sweep/shard-*; do
    python3 -c "import json,sys; r=json.load(open(sys.argv[1])); print(sys.argv[2], 'shard', r['shard']['index'], 'of', r['shard']['count'], 'in', round(r['wall_time_s'], 2), 's on', r['backend']['kind'])" "$d/.gpusweep-parts/shard.json" "$(basename "$d")"
done

echo "== gpusweep merge"
"$bin" merge "$work"/sweep/shard-* --out "$work/merged" --quiet
# shellcheck disable=SC2086
"$bin" $args --out "$work/whole" --quiet
for f in $(cd "$work/whole" && ls); do
    case $f in
        run.json) ;;
        *) cmp "$work/whole/$f" "$work/merged/$f" ;;
    esac
done
python3 - "$work/whole/run.json" "$work/merged/run.json" <<'PY'
import json, sys
a, b = (json.load(open(p)) for p in sys.argv[1:3])
shards = [s["shard"]["index"] for s in b["shards"]]
for r in (a, b):
    for k in ("wall_time_s", "phases", "device_busy_share", "command", "shards", "computed_by"):
        r.pop(k, None)
assert a == b, "run.json differs beyond its timing fields"
print(f"run.json: equal but for timing; merged from shards {shards}")
PY
echo "slurm: 3 array tasks merged into the files of one run: $(cd "$work/merged" && ls | wc -l) files identical"
