#!/usr/bin/env bash
# Regenerate the comparison tables and overlay figures of docs/results.md (~15 min on 2 cores).
# Full run directories go to out/compare_<preset>/; the tables and overlays are copied here.
set -euo pipefail
cd "$(dirname "$0")/.."
for p in case1 case2 case3 case1_payload case1_stiff_wall case1_soft_wall case1_realistic; do
  anic compare "$p" --out "out/compare_$p" --no-figures > /dev/null
  mkdir -p "docs/compare/$p"
  cp "out/compare_$p/comparison.md" "out/compare_$p/comparison.csv" "docs/compare/$p/"
  cp out/compare_$p/figures/overlay_*.png "docs/compare/$p/"
done
