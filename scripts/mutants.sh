#!/usr/bin/env bash
# Mutation testing of the math modules with cargo-mutants (outside `make test`):
# every mutant of src/{camera,homography,decompose,features,control} must make
# the unit tests or the math integration tests (properties, reference,
# experiments) fail. Usage: scripts/mutants.sh [SHARD]   e.g. 0/12 (round robin),
# or "all" (about 1,550 mutants, ~25 s each on 2 cores).
# The survivors go to mutants.out/missed.txt; docs/mutants.md quotes them.
set -euo pipefail
cd "$(dirname "$0")/.."
shard=${1:-0/12}
command -v cargo-mutants >/dev/null || cargo install --locked cargo-mutants
files=()
for module in camera homography decompose features control; do
  files+=(--file "src/$module/*.rs")
done
shard_args=()
[ "$shard" = all ] || shard_args=(--shard "$shard" --sharding round-robin)
# cargo-mutants exits 2 when mutants survive and 3 on timeouts (the summary
# below says which); 1 (usage) and 4 (the unmutated tests fail) are errors.
rc=0
cargo mutants --profile mutants "${files[@]}" --exclude src/camera/conformance.rs \
  "${shard_args[@]}" --timeout 300 \
  -- --lib --test properties --test reference --test experiments || rc=$?
case $rc in 0|2|3) ;; *) echo "cargo mutants failed (exit $rc)" >&2; exit "$rc" ;; esac

# The survivors, for docs/mutants.md (the classification there is written
# by whoever reads them: a test to add, or why the mutant is equivalent).
count() { [ -f "mutants.out/$1.txt" ] && wc -l < "mutants.out/$1.txt" || echo 0; }
echo "caught $(count caught), missed $(count missed), unviable $(count unviable), timeout $(count timeout)"
echo "missed:"; cat mutants.out/missed.txt 2>/dev/null || true
