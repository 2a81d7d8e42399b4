#!/usr/bin/env bash
# Reproduces the figures and numbers of validation/cantilever_coupled.md:
# the PD-only, BEM-only and coupled cantilevers under both loads, their
# histories at A and B overlaid (PNG) with RMS differences, the modes of the
# coupled cases and the integrator comparison. About a minute on 2 cores.
# Usage: validation/cantilever_coupled.sh  (from the repository root)
set -euo pipefail
cargo build --release --quiet --bin bempd --example overlay_histories
B=target/release/bempd
O=target/release/examples/overlay_histories
R=results/validation_coupled
F=validation/figures
mkdir -p "$R/cases" "$F"

# Harmonic variants of the collocation cases (the shipped ones are transient).
for dx in 3 1.5 1; do
  sed -e "s/name = \"collocation_dx$dx\"/name = \"collocation_dx${dx}_harmonic\"/" \
      -e 's/time = { kind = "step", t0 = 0.0, t1 = 0.5 }/time = { kind = "harmonic", omega = 27.0 }/' \
      cases/cantilever/collocation_dx$dx.toml > "$R/cases/collocation_dx${dx}_harmonic.toml"
done

run() { "$B" run "$1" --out "$R/$2" --quiet; }
for load in transient harmonic; do
  run cases/cantilever/pd_only_$load.toml pd_only_$load
  run cases/cantilever/bem_only_$load.toml bem_only_$load
  run cases/cantilever/two_sub_$load.toml two_sub_$load
  run cases/cantilever/three_sub_$load.toml three_sub_$load
done
for dx in 3 1.5 1; do
  run cases/cantilever/collocation_dx$dx.toml colloc_dx${dx}_transient
  run "$R/cases/collocation_dx${dx}_harmonic.toml" colloc_dx${dx}_harmonic
done

echo "== histories (reference: PD-only)"
for load in transient harmonic; do
  for p in A B; do
    echo "-- $load, $p.uy"
    "$O" "$F/coupled_${load}_$p.png" "$p.uy" \
      "PD-only=$R/pd_only_$load/history.csv" \
      "BEM-only=$R/bem_only_$load/history.csv" \
      "two-sub=$R/two_sub_$load/history.csv" \
      "three-sub=$R/three_sub_$load/history.csv"
    echo "-- $load, $p.uy, collocation"
    "$O" "$F/collocation_${load}_$p.png" "$p.uy" \
      "PD-only=$R/pd_only_$load/history.csv" \
      "dx3=$R/colloc_dx3_$load/history.csv" \
      "dx1.5=$R/colloc_dx1.5_$load/history.csv" \
      "dx1=$R/colloc_dx1_$load/history.csv"
  done
done

echo "== modes"
for c in pd_only_transient bem_only_transient two_sub_transient three_sub_transient collocation_dx3 collocation_dx1.5 collocation_dx1; do
  extra=""
  case $c in pd_only*) ;; *) extra="--spectrum" ;; esac
  echo "-- $c"
  "$B" modes cases/cantilever/$c.toml --count 3 $extra --out "$R/modes_$c" | grep -v "^results"
done

echo "== static"
for c in two_sub_transient three_sub_transient collocation_dx3 collocation_dx1.5 collocation_dx1; do
  echo "-- $c"
  "$B" static cases/cantilever/$c.toml --out "$R/static_$c" | grep -v "^results"
done

echo "== integrators (the shipped cases: paper's dt = 2e-4 s, rayleigh_beta = 1e-4 s)"
for c in two_sub_transient two_sub_harmonic three_sub_transient three_sub_harmonic; do
  echo "-- $c"
  "$B" compare cases/cantilever/$c.toml --out "$R/compare_$c" --quiet || true
  cat "$R/compare_$c/compare.csv"
  cp "$R/compare_$c/compare.png" "$F/compare_$c.png"
done
echo "== integrators without the damping (rayleigh_beta = 0), dt = 2e-4 and 5e-4 s"
for c in two_sub_transient three_sub_transient; do
  sed 's/^rayleigh_beta = 1.0e-4/rayleigh_beta = 0.0/' cases/cantilever/$c.toml > "$R/cases/${c}_undamped.toml"
  for dt in 2e-4 5e-4; do
    echo "-- $c undamped, dt = $dt"
    "$B" compare "$R/cases/${c}_undamped.toml" --dt $dt --out "$R/compare_${c}_undamped_$dt" --quiet || true
    cut -d, -f1-9 "$R/compare_${c}_undamped_$dt/compare.csv"
  done
done
echo "-- two_sub_transient undamped vs damped (newmark-modified, dt = 5e-4 s)"
"$B" run "$R/cases/two_sub_transient_undamped.toml" --dt 5e-4 --out "$R/two_sub_undamped_5e-4" --quiet
"$B" run cases/cantilever/two_sub_transient.toml --dt 5e-4 --out "$R/two_sub_damped_5e-4" --quiet
"$O" "$F/two_sub_damping_effect_A.png" A.uy \
  "undamped=$R/two_sub_undamped_5e-4/history.csv" "damped=$R/two_sub_damped_5e-4/history.csv"
