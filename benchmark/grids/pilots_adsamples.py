"""FA-OPD's cost is mostly its action distillation's rows, not the teacher: each PPO minibatch of 128 transitions
carries 1024 joint samples of the teacher through the student's actor and back (the reference's count), 8× the
rows of PPO's own loss (README "FA-OPD on the six tasks", the SPS paragraph). Does the pool of 32768 joint
samples per rollout keep its gain on Maze2d (`pilots_adteacher`: a pool of 8192 fell back to cloning's level) when
each minibatch draws only as many samples as it has transitions (128)? One flag changed from the default, at the
faopd6 budgets and evaluation, against faopd6's `fa-opd` runs of the same seeds. Maze2d first (the task the pool
matters on), then Walker2d (where the actor's rows cost most), then Hopper.

    python benchmark/run.py pilots_adsamples --workers 1
"""

STUDY = "pilots_adsamples"
SEEDS = [1, 2]
TASKS = {  # as in faopd6
    "faopd_envs:Maze2d-v0": {"steps": 499_712, "flags": "--eval-episodes 50"},
    "Walker2d-v5": {"steps": 999_424, "flags": "--eval-episodes 10"},
    "Hopper-v5": {"steps": 999_424, "flags": "--eval-episodes 10"},
}
ALGORITHMS = {
    "fa-opd-ad128": "faopd_ppo.py --ad-teacher-samples 128 --ad-teacher-pool 32768",
}
COMMON = "--eval-every 50000"
