#!/usr/bin/env python3
"""Markdown table of a sweep's report.json: per input and variant, each metric as
"mean (worst @seed)" with 3 significant digits, in the order of the spec's metrics.

    python3 bench/tools/sweep_table.py out/sweep-issue15/report.json [--metrics K1,K2,...]

The figures in bench/README.md's sweep sections are made with it (the sweep's own report.md
has the same numbers with std and median too)."""
import argparse
import json
import sys


def fmt(v):
    return f"{v:.3g}" if abs(v) >= 1e-3 or v == 0 else f"{v:.2e}"


def main():
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("report")
    p.add_argument("--metrics", help="comma-separated metric keys (default: all in the report)")
    a = p.parse_args()
    try:
        groups = json.load(open(a.report))["groups"]
    except (OSError, ValueError, KeyError) as e:
        sys.exit(f"{a.report}: not a sweep report.json ({e})")
    keys = a.metrics.split(",") if a.metrics else list(groups[0]["metrics"].keys())
    print("| input | variant | ok | " + " | ".join(keys) + " |")
    print("|---" * (3 + len(keys)) + "|")
    for g in groups:
        cells = []
        for k in keys:
            m = g["metrics"].get(k) or g.get("all_metrics", {}).get(k) or {"n": 0}
            cells.append("–" if m["n"] == 0 else
                         f"{fmt(m['mean'])} ({fmt(m['worst'])} @{m['worst_seed']})")
        print(f"| {g['input']} | {g['variant']} | {g['ok']}/{g['cells']} | " + " | ".join(cells) + " |")


if __name__ == "__main__":
    main()
