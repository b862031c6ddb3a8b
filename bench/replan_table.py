#!/usr/bin/env python3
"""Turns bench_replan JSON output (with repetitions) into the README table: medians over the
repetitions of each counter, and the legacy / current ratio of the per-replan medians.

Usage: build/bin/bench_replan --benchmark_repetitions=5 --benchmark_report_aggregates_only=true \
         --benchmark_out=replan.json --benchmark_out_format=json && bench/replan_table.py replan.json
"""
import json
import sys

rows = {}
for b in json.load(open(sys.argv[1]))["benchmarks"]:
    if b.get("aggregate_name", "median") != "median":
        continue
    name = b["run_name"].split("/")[0].replace("BM_ReplanSplitS_", "").lower()
    rows[name] = b
cols = ["median_ms", "p95_ms", "median_cpu_ms", "p95_cpu_ms", "rejected", "mean_iterations",
        "mean_plan_s"]
print("| settings | states | " + " | ".join(cols) + " |")
print("|---|---|" + "---|" * len(cols))
for name in ("legacy", "current"):
    if name in rows:
        r = rows[name]
        print(f"| {name} | {r['states']:.0f} | " + " | ".join(f"{r[c]:.3g}" for c in cols) + " |")
if "legacy" in rows and "current" in rows:
    for c in ("median_ms", "median_cpu_ms"):
        print(f"\nlegacy / current {c}: {rows['legacy'][c] / rows['current'][c]:.2f}")
