"""On Maze2d FA-OPD does better without action distillation (`pilots_maze`: β = 0 ends at 0.78 / 0.82 where the
default β = 2 ends at 0.52 / 0.48; README "FA-OPD on the six tasks"). Does the default's AD earn its place on the
other tasks? The reward alone (β = 0) and β falling linearly from 2 to 0 over the run (`--beta-schedule linear`)
at the faopd6 budgets and evaluation, against faopd6's `fa-opd` runs of the same seeds (commands that differ only
by the flag).

    python benchmark/run.py pilots_beta --workers 2 --only '^(?!faopd_envs:(Maze2d|FetchPick)-v0__fa-opd-beta0__)'

(β = 0 on Maze2d is pilots_maze's, and Fetch-pick has only the β-linear runs: the report counts those two cells
as not run.) Fetch-pick's β-linear runs were left unrun (2026-12-24) once Hopper had answered (it loses there, so
the default stays β = 2; README "FA-OPD on the six tasks"): `--only 'FetchPick.*betalinear'` makes them.
"""

STUDY = "pilots_beta"
SEEDS = [1, 2]
TASKS = {  # as in faopd6
    "faopd_envs:HandRotate-v0": {"steps": 299_008, "flags": "--eval-episodes 50"},
    "Walker2d-v5": {"steps": 999_424, "flags": "--eval-episodes 10"},
    "Hopper-v5": {"steps": 999_424, "flags": "--eval-episodes 10"},
    # Ant-goal (2026-12-22): GAIL's seed 1 walks 3.0 m there where FA-OPD's stays at 0.6 m; is it the AD term?
    "faopd_envs:AntGoal-v0": {"steps": 499_712, "flags": "--eval-episodes 50"},
    # Maze2d and Fetch-pick: fa-opd-betalinear only (2026-12-22; see the command above)
    "faopd_envs:Maze2d-v0": {"steps": 499_712, "flags": "--eval-episodes 50"},
    "faopd_envs:FetchPick-v0": {"steps": 499_712, "flags": "--eval-episodes 50"},
}
ALGORITHMS = {
    "fa-opd-beta0": "faopd_ppo.py --beta 0",
    # the defaults (AD at the teacher's joint samples) with β falling from 2 to 0, on every task here
    # (`--only 'betalinear'`): the AD to start the gait, the reward alone to finish (README "FA-OPD on the six tasks")
    "fa-opd-betalinear": "faopd_ppo.py --beta-schedule linear",
}
COMMON = "--eval-every 50000"
