#!/bin/sh
# The clean-start diagnosis, one factor at a time: the still tank from rest (dx = H/40, 0-2 s), the
# standing wave (50 particles per depth, four periods), for the options that act without
# gravity the elliptic drop and, for the best variant, the Lobovsky dam break (dx = 5 mm, to 0.8 s). Rows go to $OUT/pressure_<case>.csv keyed by preset and options; the
# metrics and targets are those of benchmarks/pressure.py (docs/methods.md cites the rows).
#
#   OMP_NUM_THREADS=1 sh benchmarks/clean_start_diagnosis.sh [start|tank|wave|drop|lobovsky ...]   # OUT=reports/bench/clean_start
#
# About 1 min (start: the tank's first three steps), 1 h (tank), 1.5 h (wave), 5 min (drop) and 15 min
# (lobovsky) on one core; each case may run alone (each writes its own file). The paper presets'
# Lobovsky rows are benchmarks/pressure.py's own.
set -e
OUT=${OUT:-reports/bench/clean_start}
PYTHON=${PYTHON:-.venv/bin/python}
CASES=${*:-start tank wave drop}
NEW=cmps-hs-hl-wc-asym-vp-shift
# gravity in the pressure with what it needs (Neumann walls, no surface stabilisation), the surface
# at half a spacing, the rate form of the compressibility and the density error off the cut supports
PRESSURE="--set body_force=pressure --set wall_pressure=neumann --set free_surface_stabilisation=none"
PRESSURE="$PRESSURE --set surface_pressure=half-spacing --set compressibility_form=rate --set density_error_support=interior"

run() {  # run CASE "PRESET ..." [--set key=value ...]; the presets and the settings split on spaces
    case=$1; presets=$2; shift 2
    # shellcheck disable=SC2086
    $PYTHON benchmarks/pressure.py --case "$case" --presets $presets --out "$OUT" $*
}

start_rows() {  # what balances gravity in the first steps from rest, one factor at a time
    run start "mps cmps cmps-hs $NEW"
    run start cmps-hs --set density_error_weight=0
    run start cmps-hs --set wall_pressure=neumann
    run start cmps-hs --set wall_pressure=neumann --set density_error_weight=0
    run start cmps-hs --set laplacian=hl-normalised
    run start cmps-hs --set surface_pressure=half-spacing
    run start cmps-hs --set compressibility_form=rate
    run start mps --set density_relaxation=1
    run start $NEW --set compressibility_mach=0
    run start $NEW --set compressibility_form=rate
    run start $NEW $PRESSURE --set gradient=difference --set density_error_weight=0
}

wave_rows() {  # the wave's one-factor rows (four periods at 50 particles per depth cost 5-10 min each)
    run wave cmps-hs --set gradient=standard
    run wave cmps-hs --set gradient=difference
    run wave $NEW $PRESSURE --set gradient=difference --set density_error_weight=0
    run wave $NEW $PRESSURE --set gradient=standard --set density_error_weight=0
    run wave $NEW $PRESSURE --set gradient=difference --set gradient_correction=gc --set density_error_weight=0 --set collision=true
    run wave $NEW $PRESSURE --set gradient=difference --set gradient_correction=gc --set density_error_weight=0 --set collision=true --set shifting=none
}

tank_rows() {
    # gravity in the prediction: the gradient form, the bed's support, the surface pressure
    run tank cmps-hs --set gradient=standard
    run tank cmps-hs --set gradient=difference
    run tank cmps-hs --set gradient=difference --set gradient_correction=gc
    run tank cmps-hs --set wall_pressure=neumann
    run tank cmps-hs --set surface_pressure=half-spacing
    run tank cmps-hs --set density_error_weight=0
    run tank $NEW --set compressibility_mach=0
    run tank $NEW --set shifting=none
    # gravity in the pressure: the gradient forms, the density-error weight, the compressibility's
    # form, the surface pressure, the collision model
    run tank $NEW $PRESSURE --set gradient=difference --set density_error_weight=0
    run tank $NEW $PRESSURE --set gradient=difference --set gradient_correction=gc --set density_error_weight=0
    run tank $NEW $PRESSURE --set gradient=standard --set density_error_weight=0
    run tank $NEW $PRESSURE --set gradient=difference --set density_error_weight=0.1
    run tank $NEW $PRESSURE --set gradient=difference --set density_error_weight=0.02
    run tank $NEW $PRESSURE --set gradient=difference --set density_error_weight=0 --set compressibility_form=absolute
    run tank $NEW $PRESSURE --set gradient=difference --set density_error_weight=0 --set surface_pressure=zero
    run tank $NEW $PRESSURE --set gradient=difference --set gradient_correction=gc --set density_error_weight=0 --set collision=true
    run tank $NEW $PRESSURE --set gradient=difference --set gradient_correction=gc --set density_error_weight=0 --set collision=true --set shifting=none
}

drop_rows() {  # the options that act without gravity, on the new preset
    run drop $NEW
    run drop $NEW --set compressibility_form=rate
    run drop $NEW --set density_error_weight=0
    run drop $NEW --set density_error_weight=0 --set compressibility_form=rate
    run drop $NEW $PRESSURE --set gradient=difference --set gradient_correction=gc --set density_error_weight=0 --set collision=true --set shifting=none
    run drop $NEW --set gradient=difference
    run drop $NEW --set free_surface_stabilisation=none
    run drop $NEW $PRESSURE --set gradient=difference --set density_error_weight=0
}

lobovsky_rows() {  # the best variant against the experiment: the sensor-1 step noise the clean start must keep
    run lobovsky $NEW $PRESSURE --set gradient=difference --set gradient_correction=gc --set density_error_weight=0 --set collision=true --set shifting=none
}

for case in $CASES; do
    [ "$case" = drop ] || [ "$case" = lobovsky ] || run "$case" "mps cmps cmps-sbv cmps-hs $NEW"  # every preset as it is
    "${case}_rows"
done
