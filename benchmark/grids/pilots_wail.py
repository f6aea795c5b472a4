"""Does WAIL's reward need a zero? Its critic's loss, E f(agent) − E f(expert) + the gradient penalty, is blind
to a constant, so nothing holds the critic's level, and in the main grid's seed-1 runs it drifted past the
±5 clip: on Hand-rotate both means fell below −20 (expert −26, agent −37 at the end), every pair was paid the
clip's bottom (reward 0 everywhere, success 0.00); on Fetch-pick both rose above +5 (12 and 7), every pair was
paid the top (success 0.00); on Hopper, Walker2d and Maze2d the level stayed inside the clip and WAIL learned.
This pilot runs WAIL with `--wail-center` (the reward f − ½(mean f on the expert pairs + mean f on the
rollout's), the midpoint as the critic's 0, as D = ½ is the logit's) against WAIL without it, the same seeds, at
the main grid's budgets: the goal tasks first (where it should help), then the locomotion tasks (where it must not
hurt). The centre became gail_ppo.py's default on this evidence; the uncentred runs (`wail`) are the main grid's
WAIL runs made before that, moved here, and the centred ones are copied into the main grid as its WAIL runs (the
same command under the new default; their final.json keeps the exp-name they were made under).

    python benchmark/run.py pilots_wail --workers 2
    python benchmark/report.py pilots_wail
"""

STUDY = "pilots_wail"
SEEDS = [1, 2]
LOCOMOTION = {"flags": "--eval-episodes 10"}
GOAL = {"flags": "--eval-episodes 50"}
TASKS = {  # as in main
    "faopd_envs:Maze2d-v0": dict(GOAL, steps=499_712),
    "faopd_envs:HandRotate-v0": dict(GOAL, steps=299_008),
    "faopd_envs:FetchPick-v0": dict(GOAL, steps=499_712),
    "Hopper-v5": dict(LOCOMOTION, steps=999_424),
    "Walker2d-v5": dict(LOCOMOTION, steps=999_424),
}
ALGORITHMS = {
    "wail-center": "gail_ppo.py --variant wail --wail-center",
    "wail": "gail_ppo.py --variant wail --no-wail-center",
}
COMMON = "--eval-every 50000"
