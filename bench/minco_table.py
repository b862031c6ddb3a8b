#!/usr/bin/env python3
"""Turns bench_minco JSON output (with repetitions) into the README table of medians and ratios.

Usage: build/bin/bench_minco --benchmark_repetitions=5 --benchmark_report_aggregates_only=true \
         --benchmark_out=minco.json --benchmark_out_format=json && bench/minco_table.py minco.json
"""
import json
import re
import sys

rows = {}
for b in json.load(open(sys.argv[1]))["benchmarks"]:
    if b.get("aggregate_name") != "median":
        continue
    m = re.match(r"BM_(Uniform)?MincoIteration/N:(\d+)/M:(\d+)", b["run_name"])
    if not m:
        continue
    key = (int(m.group(2)), int(m.group(3)))
    per_piece = b["cpu_time"] / 1e3 / (key[0] * key[1])  # ns -> us per piece
    rows.setdefault(key, {})["uniform" if m.group(1) else "general"] = per_piece
print("| N | M | general us/piece | uniform us/piece | uniform / general |")
print("|---|---|---|---|---|")
worst = 0.0
for (n, m), r in sorted(rows.items()):
    ratio = r["uniform"] / r["general"]
    worst = max(worst, ratio)
    print(f"| {n} | {m} | {r['general']:.3f} | {r['uniform']:.3f} | {ratio:.2f} |")
print(f"\nworst ratio {worst:.2f}; worst general {max(r['general'] for r in rows.values()):.3f} us/piece")
