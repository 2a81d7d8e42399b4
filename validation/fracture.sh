#!/usr/bin/env bash
# Reproduces the full-PD numbers and figures of validation/fracture.md: the
# notched glass plate at 12, 0.2 and 22 MPa (Δx = 1 mm) and at 12 MPa with
# Δx = 0.5 mm, Kalthoff–Winkler full PD, and the low-rank benchmark. About 6 minutes on 2 cores.
# Usage: validation/fracture.sh  (from the repository root)
set -euo pipefail
cargo build --release --quiet --bin bempd
B=target/release/bempd
R=results/validation_fracture
F=validation/figures
mkdir -p "$R/cases" "$F"
C=cases/notched_plate/pd_12mpa.toml
sed 's/12.0e6/0.2e6/g; s/name = "pd_12mpa"/name = "pd_0.2mpa"/' $C > "$R/cases/pd_0.2mpa.toml"
sed 's/12.0e6/22.0e6/g; s/name = "pd_12mpa"/name = "pd_22mpa"/' $C > "$R/cases/pd_22mpa.toml"
sed -e 's/spacing = 0.001$/spacing = 0.0005/' \
    -e 's/max = \[0.1, 0.001\] }, { min = \[0.0, 0.039\]/max = [0.1, 0.0005] }, { min = [0.0, 0.0395]/' \
    -e 's/at = \[0.05, 0.0395\]/at = [0.05, 0.03975]/' -e 's/name = "pd_12mpa"/name = "pd_12mpa_dx05"/' \
    $C > "$R/cases/pd_12mpa_dx05.toml"
for c in $C "$R/cases/pd_0.2mpa.toml" "$R/cases/pd_22mpa.toml" "$R/cases/pd_12mpa_dx05.toml"; do
  n=$(basename "$c" .toml)
  "$B" run "$c" --out "$R/$n" --quiet
  python3 - "$R/$n/summary.json" <<'PY'
import json, sys
d = json.load(open(sys.argv[1]))
e = d["energy"]
bal = (e["kinetic"] + e["strain"] + e["broken_bonds"]) / e["external_work"] - 1 if e["external_work"] else 0
print(d["case"], d["status"], "nodes", d["nodes"]["total"], "broken", d["bonds"]["broken"], d["crack"],
      "factorizations", d["solver"]["factorizations"], "updates", d["solver"]["low_rank_updates"],
      "stepping", round(d["timing_s"]["stepping"], 2), "s, total", round(d["timing_s"]["total"], 2), "s, energy balance", f"{bal:.1e}")
PY
done
for s in 000400 000800 001200 001600; do cp "$R/pd_12mpa/plots/damage_$s.png" "$F/notched_pd_12mpa_damage_$s.png"; done
cp "$R/pd_22mpa/plots/damage_001600.png" "$F/notched_pd_22mpa_damage_001600.png"
cp "$R/pd_12mpa_dx05/plots/damage_001600.png" "$F/notched_pd_12mpa_dx05_damage_001600.png"
"$B" run cases/kalthoff_winkler/pd.toml --out "$R/kalthoff_winkler_pd" --quiet
python3 -c "import json; d = json.load(open('$R/kalthoff_winkler_pd/summary.json')); print(d['case'], d['crack'], d['bonds'], d['timing_s']['total'])"
cp "$R/kalthoff_winkler_pd/plots/damage_001350.png" "$F/kalthoff_winkler_pd_damage_001350.png"
cargo bench --bench fracture 2>/dev/null | tail -3
