#!/bin/bash
# make test-slurm: start a one-node Slurm from Debian's slurm-wlm (installed
# when missing; needs root), run datasets/sweeps/smoke.toml as a 3-task job
# array through scripts/sweep.sbatch, merge the shards, and check the merged
# runs.csv and table.csv equal a single run's. Not part of `make test`.
set -euo pipefail
cd "$(dirname "$0")/.."
if ! command -v slurmctld >/dev/null; then
    DEBIAN_FRONTEND=noninteractive apt-get install -y -q slurm-wlm
fi
scripts/slurm-local.sh
cargo build --release --locked
out=$(mktemp -d "${TMPDIR:-/tmp}/vsphere-slurm.XXXXXX")
VSPHERE="$PWD/target/release/vsphere" sbatch --wait --array=0-2 --chdir="$PWD" \
    --output="$out/%x-%A_%a.out" --export=ALL \
    scripts/sweep.sbatch datasets/sweeps/smoke.toml "$out"
target/release/vsphere sweep-merge "$out"/shard-* --out "$out/merged" >/dev/null
target/release/vsphere sweep datasets/sweeps/smoke.toml --out "$out/single" >/dev/null
for f in runs.csv table.csv; do
    cmp "$out/merged/$f" "$out/single/$f"
done
echo "test-slurm: 3 array tasks ran ($(ls -d "$out"/shard-* | wc -l) shard folders, $(($(wc -l < "$out/merged/runs.csv") - 1)) runs); merged runs.csv and table.csv equal the single run's ($out)"
sacct -n -X -o JobID,JobName,State,Elapsed 2>/dev/null | tail -4 || true
