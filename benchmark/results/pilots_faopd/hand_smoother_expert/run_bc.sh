#!/bin/bash
# FP on the two 2000-transition datasets of README.md, 2 seeds. The shipped slice was made with:
#   python -c "import numpy as np, json; d = dict(np.load('demos/faopd_envs_HandRotate-v0.npz')); n = 2000
#   out = {k: (v[:n] if k != 'metadata' else v) for k, v in d.items()}; out['truncations'][-1] |= not out['terminations'][-1]
#   m = json.loads(str(d['metadata'])); m['num_transitions'] = n; out['metadata'] = np.array(json.dumps(m))
#   np.savez('/tmp/hand_shipped_2000.npz', **out)"
cd /work/main
for seed in 1 2; do
for name in shipped k4; do
  if [ $name = shipped ]; then d=/tmp/hand_shipped_2000.npz; else d=/tmp/hand_k4/faopd_envs_HandRotate-v0.npz; fi
  .venv/bin/python bc_flow.py --env-id faopd_envs:HandRotate-v0 --demo-path $d --num-gradient-steps 20000 --eval-every 10000 --eval-episodes 50 --seed $seed --exp-name handbc-$name > /tmp/hand_bc_${name}_$seed.log 2>&1
  echo "$name seed $seed: $(tail -n 1 /tmp/hand_bc_${name}_$seed.log)"
done; done
echo DONE
