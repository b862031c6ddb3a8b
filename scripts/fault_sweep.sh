#!/usr/bin/env bash
# Completion of the closed loop (default mode) against dropped frames and detection latency:
# one `racer simulate --seeds` batch per value, the other fault at its default, one table row
# per value. Usage: scripts/fault_sweep.sh [SEEDS] [TRACK]   (default 1..20, the default track)
# Environment: RACER (the racer binary, default build/bin/racer), DROPS and LATENCIES (lists).
set -euo pipefail
cd "$(dirname "$0")/.."
seeds=${1:-1..20}
track=${2:-}
racer=${RACER:-build/bin/racer}
drops=${DROPS:-"0 0.1 0.2 0.3 0.4 0.5"}
latencies=${LATENCIES:-"0 0.05 0.1 0.15 0.2"}
[[ -x "$racer" ]] || { echo "fault_sweep: $racer is not an executable (build first)" >&2; exit 2; }
out=$(mktemp -d)
trap 'rm -rf "$out"' EXIT

row() {  # label json
  python3 - "$1" "$2" <<'PY'
import json, sys
label, path = sys.argv[1], sys.argv[2]
d = json.load(open(path))
lap = d.get("lap_time") or {}
mean = lap.get("mean")
causes = ", ".join(f"{k} {v}" for k, v in sorted(d.get("failures_by_cause", {}).items()))
print(f"| {label} | {d['completed']} / {d['runs']} | {mean:.2f} s |" if mean is not None
      else f"| {label} | {d['completed']} / {d['runs']} | - |", causes or "-", "|")
PY
}

echo "| fault | completed | mean lap | failures |"
echo "|---|---|---|---|"
for p in $drops; do
  "$racer" simulate $track --seeds "$seeds" --drop-frames "$p" >"$out/d.json" 2>/dev/null || true
  row "--drop-frames $p" "$out/d.json"
done
for l in $latencies; do
  "$racer" simulate $track --seeds "$seeds" --detection-latency "$l" >"$out/l.json" 2>/dev/null || true
  row "--detection-latency $l" "$out/l.json"
done
