"""The reference code's action distillation, on joint (s, a) samples of the c=1 teacher (`--ad-states teacher`),
is the one change that lifted Maze2d (`pilots_maze`: 0.70 on seed 1, the default 0.52), where the teacher's
a | s at the student's states is no better than chance (README "FA-OPD on the six tasks"); but drawing fresh
samples for every minibatch ran at 140 steps/s. Its cheap form, one pool of joint samples per rollout that the
minibatches draw from (`--ad-teacher-draw rollout`), with as many joint samples per minibatch as PPO's minibatch
has transitions (128: a pool of 4096 per rollout) and with the per-minibatch form's own 1024 (a pool of 32768
joint samples of 40 Euler steps per rollout: 1.3M teacher passes over rows, the default's AD 4096 × 100 = 0.4M), on a goal task and three others, at the faopd6
budgets and evaluation, against faopd6's `fa-opd` runs of the same seeds (commands that differ only by the flags).

    python benchmark/run.py pilots_adteacher --workers 2
"""

STUDY = "pilots_adteacher"
SEEDS = [1, 2]
TASKS = {  # as in faopd6
    "faopd_envs:Maze2d-v0": {"steps": 499_712, "flags": "--eval-episodes 50"},
    "Walker2d-v5": {"steps": 999_424, "flags": "--eval-episodes 10"},
    "Hopper-v5": {"steps": 999_424, "flags": "--eval-episodes 10"},
    "faopd_envs:HandRotate-v0": {"steps": 299_008, "flags": "--eval-episodes 50"},
    "faopd_envs:FetchPick-v0": {"steps": 499_712, "flags": "--eval-episodes 50"},
}
ALGORITHMS = {
    "fa-opd-adteacher-rollout": "faopd_ppo.py --ad-states teacher --ad-teacher-draw rollout --ad-teacher-samples 128 "
                                "--ad-teacher-steps 40",
    # the pool at the per-minibatch form's own sample count (1024 per minibatch, a pool of 32768): does the
    # per-minibatch form's 0.70 (pilots_maze, seed 1) survive the cheap draw?
    "fa-opd-adteacher-rollout1024": "faopd_ppo.py --ad-states teacher --ad-teacher-draw rollout --ad-teacher-steps 40",
    # the same pool with a quarter of the Euler steps (10 of 40), a quarter of its sampling cost (run after the fix
    # that drops the absorbing pair's samples from AD): Maze2d keeps the gain (README "FA-OPD on the six tasks")
    "fa-opd-adteacher-rollout1024-k10": "faopd_ppo.py --ad-states teacher --ad-teacher-draw rollout "
                                        "--ad-teacher-steps 10",
    # a quarter of the pool (8192 joint samples per rollout, each minibatch still drawing 1024) with 10 Euler
    # steps, a sixteenth of the 1024 pool's sampling cost: is it the minibatch's 1024 or the pool's size that
    # lifts Maze2d? (after the same fix) The pool's size: Maze2d falls back to the default's level
    "fa-opd-adteacher-pool8192-k10": "faopd_ppo.py --ad-states teacher --ad-teacher-draw rollout "
                                     "--ad-teacher-pool 8192 --ad-teacher-steps 10",
    # next: the same with β falling linearly from 2 to 0, so that the reward alone (which on Maze2d goes past
    # cloning: β = 0 ends at 0.78 / 0.82) shapes the end of the run
    "fa-opd-adteacher-rollout-betalinear": "faopd_ppo.py --ad-states teacher --ad-teacher-draw rollout "
                                           "--ad-teacher-samples 128 --ad-teacher-steps 40 --beta-schedule linear",
}
COMMON = "--eval-every 50000"
