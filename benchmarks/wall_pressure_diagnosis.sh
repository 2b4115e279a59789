#!/bin/sh
# The wall-pressure diagnosis, one factor at a time: the Lobovsky dam break to 0.8 s at dx = 10 mm
# (about 1 min a run on one core; the resolution rows at 20 and 5 mm), each line changing one option
# of cmps-hs or of the new preset. Each row gives the sensor figures of benchmarks/pressure.py and
# the wall profile's over the plateau window 0.55-0.8 s: the depth at the wall h/H, the force over
# rho g h^2/2, and the shares of the near-wall band with p <= 0 and flagged free surface
# (docs/methods.md cites the rows; docs/measures.md defines the measures).
#
#   OMP_NUM_THREADS=1 sh benchmarks/wall_pressure_diagnosis.sh   # OUT=reports/bench/wall_pressure; ~30 min
set -e
OUT=${OUT:-reports/bench/wall_pressure}
PYTHON=${PYTHON:-.venv/bin/python}
NEW=cmps-hs-hl-wc-asym-vp-shift

run() {  # run DX "PRESET ..." [--set key=value ...]
    dx=$1; presets=$2; shift 2
    # shellcheck disable=SC2086
    $PYTHON benchmarks/pressure.py --case lobovsky --dx "$dx" --presets $presets --out "$OUT" "$@"
}

run 0.01 "mps cmps cmps-sbv cmps-hs $NEW"                  # every preset as it is
# the density-error term: it gives a sparse near-wall column a suction that the clipping removes
run 0.01 "cmps-hs $NEW" --set density_error_weight=0
run 0.01 "cmps-hs $NEW" --set density_error_weight=0.05
run 0.01 "cmps-hs $NEW" --set density_error_support=interior
run 0.01 "$NEW" --set clip_negative_pressure=false
# the free-surface criterion and the virtual particles
run 0.01 cmps-hs --set free_surface=number-density-and-asymmetry
run 0.01 "$NEW" --set free_surface=number-density
run 0.01 cmps-hs --set free_surface_stabilisation=virtual-particles
run 0.01 "$NEW" --set free_surface_stabilisation=none --set collision=true
# the walls, the gradient form next to them, shifting, the compressibility
run 0.01 "cmps-hs $NEW" --set wall_pressure=neumann
run 0.01 "cmps-hs $NEW" --set gradient=difference --set gradient_correction=gc
run 0.01 "$NEW" --set shifting=none
run 0.01 "$NEW" --set compressibility_mach=0
# resolution
run 0.02 "cmps-hs $NEW"
run 0.02 "cmps-hs $NEW" --set density_error_weight=0
run 0.005 "cmps-hs $NEW" --set density_error_weight=0
