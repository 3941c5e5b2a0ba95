#!/bin/bash
# A 2-task Slurm job array against two local runners on the same machine: the same design
# and cases, each campaign meshing itself, two rounds (BENCHMARKS.md, issue 37). Needs a
# running Slurm with two free CPUs (SLURM_CONF as its commands need it; on one machine, the
# single-node cluster like the one crates/softkin-cli/tests/slurm.rs writes and starts).
# Usage: scripts/slurm-bench.sh BIN WORKDIR CASES
set -eu
B=$(realpath "$1"); W=$2; N=$3
DESIGN=$(realpath "$(dirname "$0")/../designs/thick-walls.toml")
OPTS="--design $DESIGN --mesh-size 0.010 --points 12 --max-increment 0.2 --gravity 0,-9.81,0 --pressure 100mbar,100mbar,100mbar --cases $N --seed 3"
rm -rf "$W"; mkdir -p "$W"; cd "$W"
for k in 1 2; do
  $B fea slurm $OPTS --tasks 2 --time 30 --campaign local$k >/dev/null
  $B fea slurm $OPTS --tasks 2 --time 30 --campaign array$k >/dev/null
  t0=$(date +%s.%N)
  $B fea --campaign local$k --jobs 1 --threads 1 --wait-locked >l1.log 2>&1 & $B fea --campaign local$k --jobs 1 --threads 1 --wait-locked >l2.log 2>&1; wait
  t1=$(date +%s.%N)
  out=$(./array$k/slurm/submit.sh); a=$(echo "$out" | sed 's/array job \([0-9]*\).*/\1/')
  while [ -n "$(squeue -h -j $a -o %i)" ]; do sleep 0.2; done
  t2=$(date +%s.%N)
  echo "round $k: local $(echo "$t1 - $t0" | bc) s, array $(echo "$t2 - $t1" | bc) s, load $(cut -d' ' -f1 /proc/loadavg)"
done
