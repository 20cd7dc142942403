#!/usr/bin/env bash
# One-shot GPU check for a machine with a real GPU (or lavapipe), meant to fit one
# call of at most 8 minutes: builds, `capflow info`, the kernel-vs-CPU comparison
# tests (backend::twins), the GPU unit tests and the whole-run tests with CI=1 (so a
# missing adapter FAILS instead of skipping), then `capflow bench --backend gpu` at
# 1500 x 500 (fluid-only step against the device copy roof, the coupled step with 1
# and 3 capsules, the driver's queue counts per step and the share of coupled steps
# whose host side job ran beside the device's step) and a fixed number of steps of
# the paper's l/d = 5, r/d = 0.75 scene at l = 500 with its MLUPs, and prints one
# table, headed by the card's name, to paste into BENCHMARKS.md. Each section prints
# its wall time.
# Usage: scripts/gpu-check.sh [out_dir]   (default target/gpu-check)
# PAPER_STEPS (default 2000) sets the length of the paper-scene run; GPU_CHECK_L
# (default 500) the lattice height of the bench and the paper scene (smoke tests on
# software adapters: e.g. GPU_CHECK_L=60). SKIP_TESTS=1 runs only the measurements.
set -euo pipefail
cd "$(dirname "$0")/.."
OUT="${1:-target/gpu-check}"
mkdir -p "$OUT"
export NODEVICE_SELECT=1 CI=1

T0=$SECONDS
lap() { echo "   ($(( SECONDS - T0 )) s so far)"; }
echo "== adapters"
if command -v vulkaninfo >/dev/null; then vulkaninfo --summary 2>/dev/null | grep -E "deviceName|deviceType|driverName" || true; fi

echo "== build"
cargo build --release 2>&1 | tail -n 2
lap
echo "== capflow info"
target/release/capflow info 2>&1 | tee "$OUT/info.log" | sed -n '1,20p'

status=0
run_tests() { # name, cargo test args...
    local name=$1; shift
    if cargo test --release "$@" -- --nocapture >"$OUT/$name.log" 2>&1; then
        echo "PASS $name"
    else
        echo "FAIL $name (see $OUT/$name.log)"; status=1
    fi
}
if [ "${SKIP_TESTS:-0}" != 1 ]; then
echo "== tests"
# every test binary built in one cargo call (linked in parallel), then run one by one
cargo test --release --no-run --lib --test gpu --test run --test membrane \
    >"$OUT/test-build.log" 2>&1 || { echo "FAIL test build (see $OUT/test-build.log)"; status=1; }
lap
run_tests kernels --lib backend::twins
run_tests gpu_units --lib backend::gpu
run_tests adapters --test gpu adapters::
run_tests scenes --test gpu scenes::
run_tests resume --test run resume::
run_tests health --test gpu health::
run_tests health_reduction --test gpu health_reduction::
run_tests coupled_step --test membrane coupled_step::
run_tests driver --test gpu driver::
lap
fi

echo "== capflow bench --backend gpu (expansion at l = ${GPU_CHECK_L:-500}: 1500 x 500 by default; 1 and 3 capsules, driver counts)"
BIN=target/release/capflow
L=${GPU_CHECK_L:-500}
if "$BIN" bench --backend gpu --l "$L" --capsule-steps 50 --driver-steps 300 \
        --json "$OUT/gpu-bench.json" >"$OUT/cli-bench.log" 2>&1; then
    echo "PASS cli bench"
else
    echo "FAIL cli bench (see $OUT/cli-bench.log)"; status=1
fi
lap
echo "== paper scene l/d = 5, r/d = 0.75, one capsule, l = ${GPU_CHECK_L:-500}"
SCENE=cases/paper/ld5.0_rd0.75_one.toml
STEPS=${PAPER_STEPS:-2000}
# t* of STEPS steps at l = 500 (u_max from the scene's Re), from a dry resolve
rm -rf "$OUT/paper"
if "$BIN" run "$SCENE" --backend gpu --l "$L" \
        --until "$(python3 -c "d = $L / 5; print($STEPS * (0.1 / 6 / d) / d)")" --out "$OUT/paper" --quiet >"$OUT/paper.log" 2>&1; then
    echo "PASS paper scene"
else
    echo "FAIL paper scene (see $OUT/paper.log)"; status=1
fi
lap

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
sed -n '/^GPU benchmark on/,$p' "$OUT/cli-bench.log" || true
echo
echo "-- table for BENCHMARKS.md"
python3 - "$OUT" "${GPU_CHECK_L:-500}" "$(( SECONDS - T0 ))" <<'PY' || true
import json, re, sys, pathlib
out = pathlib.Path(sys.argv[1])
b = json.loads((out / "gpu-bench.json").read_text())
s = [x for x in b["sizes"] if (x["nx"], x["ny"]) == (1500, 500)] or b["sizes"][-1:]
s = s[0]
log = (out / "cli-bench.log").read_text()
caps = dict((int(n), float(r)) for n, r in re.findall(r"^\s+(\d+)\s+\d+\s+[\d.]+\s+([\d.]+)x", log, re.M))
try:
    summ = json.loads((out / "paper" / "summary.json").read_text())
    per_t = summ["step_s"] / summ["t_star"]
    paper = (f"{summ['mlups']:.0f} MLUPs, {per_t:.0f} s of stepping per t* ({summ['steps']} steps, "
             f"{summ['wall_s']:.1f} s wall incl. start-up and output)")
except Exception as e:
    paper = f"not measured ({e})"
drv = re.findall(r"^(fluid only|1 capsule|3 capsules)\s+(\d+)\s+(\d+)\s+([\d.]+)\s+([\d.]+)\s+([\d.]+)\s+([\d.]+)\s+([\d.]+)\s+(\S+)\s+(\S+)\s*$", log, re.M)
name = b["adapter"]["name"]
ok = lambda v, goal: "met" if v else f"NOT met (goal {goal})"
print(f"| GPU | {name} ({b['adapter']['backend']} / {b['adapter']['device_type']}) |")
print("|---|---|")
if b["adapter"]["device_type"] == "Cpu":
    print(f"| note | no real GPU here: {name} is a software adapter; the counts (submissions, waits, bytes per step) hold on any card, the times do not |")
print(f"| fluid-only, {s['nx']} x {s['ny']} | {s['mlups']:.0f} MLUPs, {s['step_us']:.1f} us/step, "
      f"{100 * s['roof_fraction']:.0f}% of the device copy roof ({s['copy_roof_gbps']:.0f} GB/s): "
      f"{ok(s['roof_fraction'] >= 0.8, '>= 80%')} |")
print(f"| queue per fluid-only step | {s['submits_per_step']:.3f} submissions, {s['waits_per_step']:.3f} waits |")
print(f"| health check | {s['health_us']:.0f} us, {s['health_bytes_down']} B read back (full fields: {s['fields_us']:.0f} us, {s['fields_bytes_down']} B) |")
for n in (1, 3):
    if n in caps:
        print(f"| {n} capsule(s) / fluid-only | {caps[n]:.2f}x: {ok(caps[n] <= 1.3, '<= 1.3x')} |")
r = b.get("round_trip")
if r:
    q = r["coupled_queue"]
    print(f"| bench round trip per coupled step ({r['points']} points) | {q['submits']} submission(s), {q['waits']} wait(s), {q['dispatches']} dispatches, {q['bytes_up']} B up, {q['bytes_down']} B down |")
for scene, steps, checks, sub, waits, disp, up, down, ov, new in drv:
    side = "" if ov == "-" else f", side job beside the device's step on {ov} of coupled steps ({new} with some read stencils built before the submission: points on new nodes or cut supports)"
    print(f"| `capflow run` per step, {scene} ({steps} steps, {checks} checks) | {sub} submissions, {waits} waits, {disp} dispatches, {up} B up, {down} B down{side} |")
print(f"| paper l/d = 5, r/d = 0.75, one capsule, l = {sys.argv[2]} | {paper} |")
print(f"| script wall time | {sys.argv[3]} s |")
print("| per-kernel (" + ("timestamps" if b["timestamps"] else "wall clock") + ") | "
      + ", ".join(f"{p['kernel']} {p['us']:.1f} us" for p in s["passes"]) + " |")
PY
exit $status
