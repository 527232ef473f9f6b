#!/usr/bin/env bash
# Tuned against tuned (docs/results.md, "Tuned against tuned"): every controller tuned by `anic tune`
# with the same budget (12 generations x 16 candidates x 8 training draws, 64 held-out draws, seed 0)
# on each scenario; ~45 min on 2 cores. Full tuning directories go to out/tuned/; report.md,
# tuned.toml and convergence.png are copied to docs/tuned/<scenario>_<controller>/, and the table
# is rebuilt by docs/make_tuned_table.py.
set -euo pipefail
cd "$(dirname "$0")/.."
for p in case1 case1_payload case1_realistic puma3; do
  for c in anic impedance_ct hybrid_pi; do
    anic tune "$p" --controller "$c" --generations 12 --out "out/tuned/${p}_$c" > /dev/null
    mkdir -p "docs/tuned/${p}_$c"
    cp "out/tuned/${p}_$c/report.md" "out/tuned/${p}_$c/tuned.toml" "out/tuned/${p}_$c/tune.json" \
       "out/tuned/${p}_$c/convergence.png" "docs/tuned/${p}_$c/"
  done
done
python docs/make_tuned_table.py
