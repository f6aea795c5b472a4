#!/usr/bin/env bash
# Teacher overhead: faopd_ppo.py's SPS over the plain PPO's (collect_experts.py --algo ppo, the same PPO code
# and sizes: 32 envs × 128 steps, 10 epochs × 32 minibatches, 2×256 networks), Hopper-v5, run side by side
# (one core each) so both see the same machine. SPS excludes evaluation time in both scripts.
set -euo pipefail
cd "$(dirname "$0")/.."
PY=${PY:-.venv/bin/python}
STEPS=${STEPS:-262144}
mkdir -p runs
$PY faopd_ppo.py --env-id Hopper-v5 --total-timesteps "$STEPS" --eval-every 0 --eval-episodes 2 \
    --exp-name sps_faopd_ppo > runs/sps_faopd.log 2>&1 &
$PY collect_experts.py --env-id Hopper-v5 --algo ppo --total-timesteps "$STEPS" --eval-every 0 --eval-episodes 2 \
    --num-demo-episodes 1 --demo-dir runs/sps_demos --expert-dir runs/sps_experts \
    --exp-name sps_plain_ppo > runs/sps_ppo.log 2>&1 &
wait
$PY benchmark/summarize.py --study sps_overhead --runs 'runs/Hopper-v5__sps_*' --title "SPS runs (Hopper-v5)"
$PY - <<'PY'
import glob, json
sps = {}
for name in ("sps_faopd_ppo", "sps_plain_ppo"):
    (path,) = glob.glob(f"benchmark/results/sps_overhead/Hopper-v5__{name}__*/final.json")
    sps[name] = json.load(open(path))["sps"]  # whole-run average: env steps / training seconds
line = (f"SPS (whole run, evaluation excluded): faopd_ppo {sps['sps_faopd_ppo']}, plain PPO {sps['sps_plain_ppo']}; "
        f"ratio {sps['sps_faopd_ppo'] / sps['sps_plain_ppo']:.2f}")
print(line)
open("benchmark/results/sps_overhead/ratio.txt", "w").write(line + "\n")
PY
