#!/usr/bin/env bash
# The main job: the seed paper's POM/steel case end to end, results and plots in runs/seed.
set -euo pipefail
cd "$(dirname "$0")/.."
bash scripts/setup.sh
out=${1:-runs/seed}
mkdir -p "$out"
.venv/bin/gearwear geometry cases/seed_pom_steel.toml | tee "$out/geometry.txt"
.venv/bin/gearwear vdi cases/seed_pom_steel.toml --csv "$out/vdi2736.csv" \
  --plot "$out/vdi2736.png" | tee "$out/vdi2736.txt"
.venv/bin/gearwear mesh cases/seed_pom_steel.toml --out "$out/mesh"
echo "results in $out"
