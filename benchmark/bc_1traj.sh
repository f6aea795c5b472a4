#!/usr/bin/env bash
# FP (bc_flow.py) and DP (bc_diffusion.py) on Hopper-v5 and Walker2d-v5 with the shipped 1-trajectory
# demonstrations, 50k gradient steps (the default), 3 seeds, default settings; two runs at a time (2 cores).
# Usage: benchmark/bc_1traj.sh Hopper-v5 [Walker2d-v5 ...]
set -euo pipefail
cd "$(dirname "$0")/.."
PY=${PY:-.venv/bin/python}
mkdir -p runs
for env in "$@"; do
    for script in bc_flow bc_diffusion; do
        for seed in 1 2 3; do
            echo "$PY $script.py --env-id $env --seed $seed > runs/bc_${env}_${script}_$seed.log 2>&1"
        done
    done
done | xargs -P 2 -I{} bash -c {}
for env in "$@"; do
    $PY benchmark/summarize.py --study "bc_${env}" --runs "runs/${env}__bc_flow__*" --runs "runs/${env}__bc_diffusion__*" \
        --title "FP and DP, $env, 1 expert trajectory (3 seeds)"
done
