#!/usr/bin/env bash
# FA-OPD on Hopper-v5 with the shipped 1-trajectory demonstration, 1M env steps, 3 seeds, default settings.
# The three seeds run at once (2 cores here: ≈ 20 min). Then the compact logs go to benchmark/results/.
set -euo pipefail
cd "$(dirname "$0")/.."
PY=${PY:-.venv/bin/python}
for seed in 1 2 3; do
    $PY faopd_ppo.py --env-id Hopper-v5 --seed "$seed" --total-timesteps 1000000 --eval-every 50000 \
        --exp-name faopd_ppo > "runs/hopper_1M_seed$seed.log" 2>&1 &
done
wait
$PY benchmark/summarize.py --study hopper_1M --runs 'runs/Hopper-v5__faopd_ppo__*' --min-steps 999424 \
    --title "FA-OPD, Hopper-v5, 1 expert trajectory (3 seeds)"
