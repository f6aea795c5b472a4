"""Is VAIL paid to fall? In the main grid's seed-1 runs VAIL's absorbing pair earns almost what a visited pair
does (Hopper-v5: r_abs 1.74 against a mean reward of 2.37, episodes of 236 steps; Walker2d-v5: 1.32 against 2.09,
140 steps), where GAIL's sits at the clip's bottom (r_abs 0): the information bottleneck keeps the discriminator
from the confidence that would make falling cost. This pilot runs VAIL without absorbing states
(`--no-absorbing`: a fall ends the return at 0, below every visited pair's clip + offset reward) against the main
grid's VAIL runs of the same seeds (the default, absorbing states), at the main grid's budgets. The goal tasks
are the other side of the question: there an episode ends on success, and without an absorbing pair a success
ends a return of positive rewards, so the agent may be paid to avoid it; Maze2d and Hand-rotate (VAIL's
nonzero goal tasks in the main grid) say whether dropping the absorbing states costs there what it gains on
locomotion.

    python benchmark/run.py pilots_vail --workers 2
    python benchmark/report.py pilots_vail
"""

STUDY = "pilots_vail"
SEEDS = [1, 2]
LOCOMOTION = {"flags": "--eval-episodes 10"}
GOAL = {"flags": "--eval-episodes 50"}
TASKS = {  # as in main
    "Hopper-v5": dict(LOCOMOTION, steps=999_424),
    "Walker2d-v5": dict(LOCOMOTION, steps=999_424),
    "faopd_envs:Maze2d-v0": dict(GOAL, steps=499_712),
    "faopd_envs:HandRotate-v0": dict(GOAL, steps=299_008),
}
ALGORITHMS = {
    "vail-noabs": "gail_ppo.py --variant vail --no-absorbing",
}
COMMON = "--eval-every 50000"
