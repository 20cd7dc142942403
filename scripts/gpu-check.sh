#!/usr/bin/env bash
# One-shot GPU check for a machine with a real GPU (or lavapipe): builds, runs the
# kernel-vs-CPU comparison tests and the whole-run tests with CI=1 (so a missing
# adapter FAILS instead of skipping), then the GPU benchmark (incl. 1500 x 500), and
# prints a short table. Usage: scripts/gpu-check.sh [out_dir]   (default target/gpu-check)
set -euo pipefail
cd "$(dirname "$0")/.."
OUT="${1:-target/gpu-check}"
mkdir -p "$OUT"
export NODEVICE_SELECT=1 CI=1

echo "== adapters"
if command -v vulkaninfo >/dev/null; then vulkaninfo --summary 2>/dev/null | grep -E "deviceName|deviceType|driverName" || true; fi

echo "== build"
cargo build --release 2>&1 | tail -n 2

status=0
run_tests() { # name, cargo test args...
    local name=$1; shift
    if cargo test --release "$@" -- --nocapture >"$OUT/$name.log" 2>&1; then
        echo "PASS $name"
    else
        echo "FAIL $name (see $OUT/$name.log)"; status=1
    fi
}
echo "== tests"
run_tests naga_layout --lib backend::gpu
run_tests kernels --test gpu_kernels
run_tests scenes --test gpu_scenes
run_tests resume --test resume
run_tests health --test gpu_health

echo "== benchmark"
if CAPFLOW_BENCH_JSON="$OUT/bench.json" cargo test --release --test gpu_bench bench_full \
        -- --ignored --nocapture >"$OUT/bench.log" 2>&1; then
    echo "PASS bench (JSON: $OUT/bench.json)"
else
    echo "FAIL bench (see $OUT/bench.log)"; status=1
fi

echo
echo "================ summary ================"
grep -h "adapter llvmpipe\|: adapter " "$OUT/kernels.log" | head -n 1 || true
echo "-- kernel vs CPU twin (max relative difference, tolerance 1e-6)"
grep -hE "^(stream_collide|boundary|fields|interpolate|spread) \[" "$OUT/kernels.log" \
    | sed -E 's/^([a-z_]+) \[([^]]*)\].*max rel diff ([0-9.e+-]+)/\1 | \2 | \3/' | sort | column -t -s '|' || true
grep -h "perturbed kernel caught" "$OUT/kernels.log" | cut -c1-160 || true
echo "-- whole runs (2000 steps, tolerance 1e-4 vs CPU f32)"
grep -hE "after 2000 steps" "$OUT/scenes.log" | grep -v perturbed | cut -c1-200 || true
echo "-- benchmark"
sed -n '/^GPU benchmark on/,/hiding it by/p' "$OUT/bench.log" || true
exit $status
