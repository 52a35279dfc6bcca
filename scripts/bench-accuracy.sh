#!/bin/bash
# bench-accuracy.sh TREE OUT: run the accuracy benchmarks of one built tree (its own .venv) into OUT.
# Only kinetrack's own methods: the peers are the same code on either side of a comparison.
# Compare two runs with scripts/compare_bench.py BEFORE_OUT AFTER_OUT.
set -u
tree=$(cd "$1" && pwd)
out=$(mkdir -p "$2" && cd "$2" && pwd)
kt="$tree/.venv/bin/kinetrack"
export KINETRACK_DATA="${KINETRACK_DATA:-$tree/../shared/data}"
cd "$tree"
run() {
    name=$1
    shift
    echo "== $name $(date +%T)"
    /usr/bin/time -f "$name %e s %M KB" "$kt" bench "$@" --out "$out/$name.json" >"$out/$name.out" 2>&1
    echo "rc $? $(date +%T)"
}
ours=kinetrack,kinetrack+latency,kinetrack_madgwick,kinetrack_mahony,kinetrack_smoother,kinetrack_smoother+latency
run orientation orientation --methods "$ours" --throughput-samples 20000
run orientation_thesis orientation --as-thesis-device --methods kinetrack,kinetrack_madgwick,kinetrack_mahony,kinetrack_smoother --throughput-samples 20000
run position position --no-peers --repeats 1
run position_thesis position --no-peers --repeats 1 --as-thesis-device
run gait gait --no-mobgap
run gait_thesis gait --no-mobgap --as-thesis-device
run falls falls
run falls_thesis falls --as-thesis-device
run activity activity
run activity_thesis activity --as-thesis-device
