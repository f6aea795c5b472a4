"""Action distillation weighted by the teacher's own confidence in its target. On Maze2d the conditional
sampler's targets at the states the student visits are no better than chance against the planner (RMS 1.10–1.16
per dimension, against 0.28 at the expert's states; Hopper, Walker2d and Fetch-pick: 0.13–0.18), and there the
teacher itself rejects them (median logit of D at (s, a_G) −10 to −17, against +3 to +4 at the expert's states;
`benchmark/results/pilots_maze/ad_target_error_student.md`). `--ad-weighting discriminator` scales each state's
AD term by D(s, a_G): distillation where the teacher recognises its target as expert-like, the reward alone
elsewhere. The faopd6 budgets and evaluation, against faopd6's `fa-opd` runs of the same seeds (commands that
differ only by the flag); Maze2d (where AD holds the student at cloning's level), Walker2d (where AD carries the
learning: β = 0 stood at 181 at 200k steps, `pilots_beta`), Hand-rotate and Hopper.

    python benchmark/run.py pilots_adweight --workers 2
"""

STUDY = "pilots_adweight"
SEEDS = [1, 2]
TASKS = {  # as in faopd6
    "faopd_envs:Maze2d-v0": {"steps": 499_712, "flags": "--eval-episodes 50"},
    "Walker2d-v5": {"steps": 999_424, "flags": "--eval-episodes 10"},
    "faopd_envs:HandRotate-v0": {"steps": 299_008, "flags": "--eval-episodes 50"},
    "Hopper-v5": {"steps": 999_424, "flags": "--eval-episodes 10"},
}
ALGORITHMS = {"fa-opd-adweight": "faopd_ppo.py --ad-states student --ad-weighting discriminator"}
COMMON = "--eval-every 50000"
