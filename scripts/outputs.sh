#!/usr/bin/env bash
# outputs.sh BIN DIR: the demo and the README's rod-model examples run with the softkin binary BIN
# in a fresh folder DIR, their stdout and stderr in DIR/log.txt. Two builds' folders compared
# file by file (`cmp`) show whether a change altered any output:
#   scripts/outputs.sh /path/to/old/softkin /tmp/old; scripts/outputs.sh target/release/softkin /tmp/new
#   diff -r /tmp/old /tmp/new    # log.txt differs in timings and the binary's path only
set -u
B=$(realpath "$1"); D=$2
repo=$(cd "$(dirname "$0")/.." && pwd)
rm -rf "$D"; mkdir -p "$D"; cd "$D" || exit 2
log() { echo "## $*" >> log.txt; "$@" >> log.txt 2>&1; echo "rc=$?" >> log.txt; }
log $B demo --output demo
log $B simulate --pressure 230mbar,0,0 --output one.json
log $B simulate --cases 200 --seed 7 --gravity 0,-9.81,0 --output sweep.json
log $B fit --representation all --dataset sweep.json --output fits.json
log $B simulate --robot --cases 20 --gravity 0,0,9.81 -o arm.json
log $B fit arm.json --model all -o arm-fits.json
log $B fk --fits arm-fits.hermite.json --sample case-0001 -o arm-fk.json
log $B simulate --robot --cases 100 --seed 1 --gravity 0,0,9.81 --id-prefix train -o arm-train.json
log $B train --dataset arm-train.json --representation hermite --epochs 30 -o arm-model
log $B predict --model arm-model --pressure 100mbar,0,50mbar,0,120mbar,0,80mbar,0,20mbar -o arm-pred.json
log $B fk --prediction arm-pred.json --robot built-in -o arm-pred-fk.json
log $B simulate --cases 30 --seed 8 --gravity 0,-9.81,0 --id-prefix test --output held-out.json
log $B train --dataset sweep.json --representation hermite --seed 1 --epochs 40 --output model-h
log $B train --dataset sweep.json --representation pcc --seed 1 --epochs 40 --output model-p
log $B predict --model model-h --pressure 200mbar,0,0 --output prediction.json
log $B evaluate --model model-h --dataset held-out.json --compare model-p --output evaluation.json
log $B ik --model model-h --target -2mm,-89mm,36.5mm --verify --output ik.json
log $B calibrate --design "$repo/designs/bending-actuator.toml" --fea "$repo/data/fea/bending-actuator.json" --output soft-calibrated.toml
log $B convert sweep.json sweep.npz
log $B convert sweep.npz sweep2.json
log $B fea collect --help
log $B plot shape --dataset sweep.json --fits fits.pcc.json fits.epcc.json fits.hermite.json --sample case-0001 --output shape.png
log $B plot errors --fits fits.pcc.json fits.epcc.json fits.hermite.json --output errors.svg
log $B plot ik --results ik.json --output ik.png
log $B plot training --model model-h --output training.png
log $B plot shape --dataset arm.json --fits arm-fits.pcc.json arm-fits.hermite.json -o arm.png
log $B fk --fits arm-fits.hermite.json -o arm-fk-all.json
log $B fk --fits arm-fits.hermite.json --measured-bases --at parameter -o arm-fk-measured.json
printf "id,x,y,z,tx,ty,tz\nt1,-0.002,-0.089,0.0365,0,-1,0\nbad,1,2\n" > ik-targets.csv
log $B ik --model model-h --targets ik-targets.csv --output ik2.csv
log $B evaluate --model model-h --dataset held-out.json
