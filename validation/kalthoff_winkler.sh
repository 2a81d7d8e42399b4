#!/usr/bin/env bash
# Reproduces the Kalthoff–Winkler BEM-PD table and figures of
# validation/fracture.md: the BEM-PD model at Δx = 2.5, 2 and 1.25 mm and
# full PD (newmark-modified, as the BEM-PD cases) at 2.5 and 1.25 mm.
# About 14 minutes here with faer (the 1.25 mm BEM-PD run takes 9 of them;
# pass `--backend umfpack` to a build with `--features suitesparse` to
# shorten it).
# Usage: validation/kalthoff_winkler.sh  (from the repository root)
set -euo pipefail
cargo build --release --quiet --bin bempd
B=target/release/bempd
R=results/validation_kalthoff_winkler
F=validation/figures
mkdir -p "$R/cases" "$F"
K=cases/kalthoff_winkler
# BEM-PD at 2.5 mm over the whole 117.45 µs (the CI variant is 30 µs)
sed -e 's/^t_end = .*/t_end = 1.1745e-4/' -e 's/^field_every = 0/field_every = 150/' -e 's/^plots = false/plots = true/' \
    -e 's/name = "kalthoff_winkler_bem_pd_short"/name = "kalthoff_winkler_bem_pd_2.5mm"/' \
    $K/bem_pd_short.toml > "$R/cases/bem_pd_2.5mm.toml"
# full PD at 2.5 and 1.25 mm with the BEM-PD cases' integrator
sed -e 's/^t_end = .*/t_end = 1.1745e-4/' -e 's/^field_every = 0/field_every = 150/' -e 's/^plots = false/plots = true/' \
    -e 's/integrator = "newmark"/integrator = "newmark-modified"/' \
    -e 's/name = "kalthoff_winkler_pd_short"/name = "kalthoff_winkler_pd_2.5mm"/' \
    $K/pd_short.toml > "$R/cases/pd_2.5mm.toml"
sed -e 's/^spacing = 0.001$/spacing = 0.00125/' -e 's/integrator = "newmark"/integrator = "newmark-modified"/' \
    -e 's/name = "kalthoff_winkler_pd"/name = "kalthoff_winkler_pd_1.25mm"/' \
    $K/pd.toml > "$R/cases/pd_1.25mm.toml"
# and on the BEM-PD cases' lattice: nodes on the edges, the notch lines node
# columns, the right pre-crack upward
sed -e 's/^horizon_factor = 3.0/horizon_factor = 3.0\nnodes_on_edges = ["left", "right", "bottom", "top"]/' \
    -e 's/\[\[0.125, 0.1\], \[0.125, 0.05\]\]/[[0.125, 0.05], [0.125, 0.1]]/' \
    -e 's/name = "kalthoff_winkler_pd_1.25mm"/name = "kalthoff_winkler_pd_1.25mm_on_edges"/' \
    "$R/cases/pd_1.25mm.toml" > "$R/cases/pd_1.25mm_on_edges.toml"
for c in "$R/cases/pd_2.5mm.toml" "$R/cases/bem_pd_2.5mm.toml" $K/bem_pd_2mm.toml "$R/cases/pd_1.25mm.toml" "$R/cases/pd_1.25mm_on_edges.toml" $K/bem_pd.toml; do
  n=$(basename "$c" .toml)
  "$B" run "$c" --out "$R/$n" --quiet "$@"
  python3 - "$R/$n/summary.json" <<'PY'
import json, sys
d = json.load(open(sys.argv[1]))
e, c = d["energy"], d["crack"]
bal = (e["kinetic"] + e["strain"] + e["broken_bonds"] + e["damping"] - e["initial"]) / e["external_work"] - 1
print(d["case"], d["status"], "nodes", d["nodes"]["total"], "broken", d["bonds"]["broken"],
      "first break", c["first_break_time"], "angle", c["angle_deg"], "tip speed", c["tip_speed_max"],
      "W", round(e["external_work"]), "KE", round(e["kinetic"]), "balance", f"{bal:+.2e}",
      "total", round(d["timing_s"]["total"], 1), "s")
PY
done
cp "$R/bem_pd/plots/damage_000750.png" "$F/kalthoff_winkler_bem_pd_damage_000750.png"
cp "$R/bem_pd/plots/damage_001350.png" "$F/kalthoff_winkler_bem_pd_damage_001350.png"
cp "$R/bem_pd_2mm/plots/damage_001350.png" "$F/kalthoff_winkler_bem_pd_2mm_damage_001350.png"
cp "$R/bem_pd_2.5mm/plots/damage_001350.png" "$F/kalthoff_winkler_bem_pd_2.5mm_damage_001350.png"
cp "$R/pd_1.25mm/plots/damage_001350.png" "$F/kalthoff_winkler_pd_1.25mm_damage_001350.png"
