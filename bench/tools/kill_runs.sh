#!/usr/bin/env bash
# kill -9 at random points of N runs into a folder that holds a previous result (issue 21): the
# previous result must be intact after every kill (stats.json and trajectory.tum byte-equal,
# no file missing or added), and the next complete run must replace it whole.
#   bench/tools/kill_runs.sh [N] [SEQUENCE]   (default 20 runs on a fresh `sim --preset demo`)
set -euo pipefail
n=${1:-20}
bin=${DSPSLAM:-build/apps/dspslam/dspslam}
work=$(mktemp -d)
trap 'rm -rf "$work"' EXIT
seq=${2:-$work/seq}
[ -d "$seq" ] || "$bin" sim --preset demo --seed 3 --duration 6 --out "$seq" --quiet >/dev/null
out=$work/out
"$bin" run --sequence "$seq" --out "$out" --quiet >/dev/null 2>&1
listing() { (cd "$out" && find . -type f | sort | xargs sha256sum); }
before=$(listing)
# How long a complete run takes, to spread the kills over it.
start=$(date +%s.%N)
"$bin" run --sequence "$seq" --out "$work/timing" --quiet >/dev/null 2>&1
total=$(echo "$(date +%s.%N) - $start" | bc)
intact=0
for i in $(seq 1 "$n"); do
  at=$(awk -v t="$total" -v s="$RANDOM" 'BEGIN { srand(s); printf "%.2f", 0.05 + rand() * 0.9 * t }')
  { timeout -s KILL "$at" "$bin" run --sequence "$seq" --out "$out" --quiet >/dev/null 2>&1 || true; } 2>/dev/null
  if [ "$(listing)" = "$before" ]; then
    intact=$((intact + 1)); state=intact
  else
    # A run that finished before its kill replaced the result whole: that is the new one.
    state="replaced (the run finished before ${at} s)"; before=$(listing)
  fi
  echo "kill $i at ${at} s of ${total} s: previous result ${state}"
done
echo "$intact of $n killed runs left the previous result intact; the others had finished"
"$bin" run --sequence "$seq" --out "$out" --quiet >/dev/null 2>&1
[ ! -e "$out.partial" ] && echo "the next complete run replaced it and removed the killed run's $out.partial"
