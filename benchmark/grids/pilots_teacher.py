"""Teacher strength on the goal tasks, where the teacher wins most easily (README "Teacher strength"): in
`faopd6` D on the student's pairs stays at 0.18 on Maze2d and 0.09 on Hand-rotate, and the ±5 logit clip binds
for 74–82 % of them. `fa-opd-du30` is FA-OPD with its defaults but 30 teacher minibatch steps per update
instead of 150, at the cpu budgets; its reference is `faopd6`'s `fa-opd` runs of the same seeds, whose commands
differ only by that flag. Hopper-v5 and Walker2d-v5 check that a weaker teacher does not cost the locomotion
tasks what it might give the goal tasks.

    python benchmark/run.py pilots_teacher --workers 2
"""

STUDY = "pilots_teacher"
SEEDS = [1, 2]
TASKS = {                                           # the faopd6 budgets and evaluation episodes
    "faopd_envs:Maze2d-v0": {"steps": 499_712, "flags": "--eval-episodes 50"},
    "faopd_envs:HandRotate-v0": {"steps": 299_008, "flags": "--eval-episodes 50"},
    "Hopper-v5": {"steps": 999_424, "flags": "--eval-episodes 10"},
    "Walker2d-v5": {"steps": 999_424, "flags": "--eval-episodes 10"},
}
ALGORITHMS = {
    "fa-opd-du30": "faopd_ppo.py --ad-states student --disc-updates 30",
}
COMMON = "--eval-every 50000"
