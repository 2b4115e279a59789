#!/bin/sh
# The diagnosis behind the new preset cmps-hs-hl-wc-asym-vp-shift, one factor at a time: each line
# changes one option of a preset's defaults and measures the pressure quality on the still tank
# (dx = H/40), the elliptic drop (dx = 5 mm) and the Lobovsky dam break at dx = 10 mm (the coarser
# resolution keeps the whole sweep to about an hour on one core). Rows go to $OUT/pressure_<case>.csv,
# keyed by preset and options; the metrics and targets are those of benchmarks/pressure.py
# (docs/methods.md cites the rows).
#
#   OMP_NUM_THREADS=1 sh benchmarks/pressure_diagnosis.sh [cmps-hs]   # OUT=reports/bench/diagnosis
set -e
PRESET=${1:-cmps-hs}
OUT=${OUT:-reports/bench/diagnosis}
PYTHON=${PYTHON:-.venv/bin/python}

measure() {
    $PYTHON benchmarks/pressure.py --case tank drop --presets "$PRESET" --out "$OUT" "$@"
    $PYTHON benchmarks/pressure.py --case lobovsky --dx 0.01 --presets "$PRESET" --out "$OUT" "$@"
}

measure                                                   # the preset itself
# free-surface misdetection
measure --set beta=0.95
measure --set free_surface=number-density-and-count
measure --set free_surface=number-density-and-asymmetry
# clipping of negative pressure
measure --set clip_negative_pressure=false
# the wall and dummy treatment (the wall-nearest bias)
measure --set wall_pressure=neumann
# the fixed density-error term and its dynamic replacement
measure --set density_error_weight=0
measure --set density_error_weight=0.05
measure --set density_error_weight=0 --set error_compensation=ecs
# the time step
measure --set courant=0.05
measure --set courant=0.1
measure --set courant=0.4
# the PPE compressibility term
measure --set compressibility=1e-7
measure --set compressibility=1e-6
# the HS source's re/r^3 against the Laplacian's w: HL in the PPE, or the Laplacian at the source's re
measure --set laplacian=hl-normalised
measure --set re_lap_over_l0=2.1
# the other later-MPS options
measure --set gradient_correction=gc
measure --set free_surface_stabilisation=space-potential
measure --set free_surface_stabilisation=virtual-particles
measure --set free_surface_stabilisation=virtual-particles --set collision=false
measure --set shifting=lind
measure --set collision=false
