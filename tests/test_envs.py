"""faopd_envs: each goal task constructs, resets and steps through `module:EnvId`, reports success on a
hand-made success and failure, and widens its initial-state spread with a larger noise ratio."""

import json
import os
import tempfile

import gymnasium as gym
import mujoco
import numpy as np
import pytest

import faopd_envs  # noqa: F401  (registers the tasks)
from conftest import ROOT, TINY, run_dirs, run_script

TASKS = {"faopd_envs:Maze2d-v0": (6, 2, 400), "faopd_envs:FetchPick-v0": (16, 4, 50),
         "faopd_envs:HandRotate-v0": (65, 20, 50), "faopd_envs:AntGoal-v0": (33, 8, 100)}


def task_of(env, cls):
    while not isinstance(env, cls):
        env = env.env
    return env


@pytest.mark.parametrize("env_id", TASKS)
def test_spaces_reset_step(env_id):
    obs_dim, act_dim, horizon = TASKS[env_id]
    env = gym.make(env_id)
    assert env.observation_space.shape == (obs_dim,) and env.action_space.shape == (act_dim,)
    assert env.spec.max_episode_steps == horizon
    obs, info = env.reset(seed=0)
    assert obs.shape == (obs_dim,) and np.isfinite(obs).all() and info["success"] is False
    obs2, _ = env.reset(seed=0)
    assert np.allclose(obs, obs2)  # seeded resets are reproducible
    for _ in range(3):
        obs, reward, terminated, truncated, info = env.step(env.action_space.sample())
        assert obs.shape == (obs_dim,) and np.isfinite(obs).all() and isinstance(info["success"], bool)
    env.close()


def test_maze_success_and_failure():
    env = gym.make("faopd_envs:Maze2d-v0")
    env.reset(seed=0, options={"start_cell": (1, 1), "goal_cell": (1, 1)})  # start in the goal's cell
    _, reward, terminated, _, info = env.step(np.zeros(2))
    assert info["success"] and terminated and reward == 1.0
    obs, _ = env.reset(seed=0, options={"start_cell": (1, 1), "goal_cell": (6, 6)})  # opposite corner
    for _ in range(20):
        obs, reward, terminated, _, info = env.step(np.zeros(2))
    assert not info["success"] and not terminated and reward == 0.0
    assert np.linalg.norm(obs[:2] - obs[4:]) > 5


def test_maze_leaves_nothing_in_the_temp_folder(tmp_path, monkeypatch):
    """gymnasium-robotics writes the maze's XML into the temp folder and keeps it; a grid makes thousands of
    envs. Each Maze2d deletes its file once the model is loaded, and still steps."""
    monkeypatch.setattr(tempfile, "tempdir", str(tmp_path))
    env = gym.make("faopd_envs:Maze2d-v0")
    env.reset(seed=0)
    env.step(env.action_space.sample())
    env.close()
    assert os.listdir(tmp_path) == []


def test_maze_success_is_within_half_a_unit_of_the_goal():
    """README "Tasks": success within 0.5 of the goal. The point set down at rest 0.4 and 0.6 from it, towards an
    open cell: the first succeeds and ends the episode, the second does not."""
    env = gym.make("faopd_envs:Maze2d-v0", goal_noise_ratio=0.0, init_noise_ratio=0.0)
    outcomes = {}
    for offset in (0.4, 0.6):
        obs, _ = env.reset(seed=0, options={"start_cell": (1, 1), "goal_cell": (1, 2)})
        task_of(env, faopd_envs.Maze2d).maze_env.point_env.set_state(obs[4:] - np.array([offset, 0.0]), np.zeros(2))
        obs, reward, terminated, _, info = env.step(np.zeros(2))
        assert np.linalg.norm(obs[:2] - obs[4:]) == pytest.approx(offset, abs=0.01)
        outcomes[offset] = (info["success"], terminated, reward)
    assert outcomes == {0.4: (True, True, 1.0), 0.6: (False, False, 0.0)}


def test_maze_coverage_subsets_are_nested():
    cells = {c: set(faopd_envs.maze_cells(c)) for c in (0.25, 0.5, 0.75, 1.0)}
    assert cells[0.25] < cells[0.5] < cells[0.75] < cells[1.0]
    assert len(cells[1.0]) == sum(row.count(0) for row in faopd_envs.MEDIUM_MAZE)
    env = gym.make("faopd_envs:Maze2d-v0", coverage=0.25)
    starts = set()
    for seed in range(40):
        env.reset(seed=seed)
        starts |= {task_of(env, faopd_envs.Maze2d).start_cell, task_of(env, faopd_envs.Maze2d).goal_cell}
    assert starts <= cells[0.25]


def test_fetch_success_and_failure():
    env = gym.make("faopd_envs:FetchPick-v0")
    obs, _ = env.reset(seed=0)
    _, _, terminated, _, info = env.step(np.zeros(4))
    assert not info["success"] and not terminated  # the goal is 0.15 above the table, the object on it
    sim = env.unwrapped
    qpos = sim._utils.get_joint_qpos(sim.model, sim.data, "object0:joint").copy()
    qpos[:3] = sim.goal  # place the object at the goal by hand
    sim._utils.set_joint_qpos(sim.model, sim.data, "object0:joint", qpos)
    mujoco.mj_forward(sim.model, sim.data)
    obs, reward, terminated, _, info = env.step(np.zeros(4))
    assert info["success"] and terminated and reward == 1.0
    assert np.linalg.norm(obs[3:6] - obs[13:16]) < 0.05


def test_hand_success_and_failure():
    env = gym.make("faopd_envs:HandRotate-v0")
    env.reset(seed=0)
    _, _, terminated, _, info = env.step(np.zeros(20))
    assert not info["success"] and not terminated  # start within ±15°, target ≥ 45° away from 0
    sim = env.unwrapped
    qpos = sim._utils.get_joint_qpos(sim.model, sim.data, "object:joint").copy()
    qpos[3:] = sim.goal[3:]  # turn the block to the target yaw by hand
    sim._utils.set_joint_qpos(sim.model, sim.data, "object:joint", qpos)
    sim._utils.set_joint_qvel(sim.model, sim.data, "object:joint", np.zeros(6))
    mujoco.mj_forward(sim.model, sim.data)
    _, reward, terminated, _, info = env.step(np.zeros(20))
    assert info["success"] and terminated and reward == 1.0


def test_ant_success_is_latched_and_episodes_do_not_end_early():
    env = gym.make("faopd_envs:AntGoal-v0")
    env.reset(seed=0)
    task = task_of(env, faopd_envs.AntGoal)
    assert abs(np.linalg.norm(task.goal) - 5.0) < 1e-9 and task.goal[1] >= 0  # direction in [0, π]
    _, _, terminated, _, info = env.step(np.zeros(8))
    assert not info["success"] and not terminated
    data = env.unwrapped.data
    data.qpos[:2] = task.goal  # carry the torso to the goal
    _, _, _, _, info = env.step(np.zeros(8))
    assert info["success"]
    data.qpos[:2] = 0.0  # and away again: success stays (latched)
    data.qpos[2] = -1.0  # upside down below the floor would end Ant-v5's episode; not this task's
    steps = 2
    while True:
        _, _, terminated, truncated, info = env.step(np.zeros(8))
        steps += 1
        assert info["success"] and not terminated
        if truncated:
            break
    assert steps == 100


@pytest.mark.parametrize("ctrl_cost", [None, 0.05])
def test_ant_expert_reward_is_ant_v5s_with_the_velocity_towards_the_goal_and_ends_when_unhealthy(ctrl_cost):
    """expert_reward=True (for training its expert): per step, the progress / dt in place of Ant-v5's forward
    velocity term, the rest of Ant-v5's reward as Ant-v5 itself computes it (a twin Ant-v5 in lockstep, with
    the same control-cost weight: Ant-v5's default, or expert_ctrl_cost's); a fall ends the episode."""
    ours, ants = ({}, {}) if ctrl_cost is None else ({"expert_ctrl_cost": ctrl_cost}, {"ctrl_cost_weight": ctrl_cost})
    env = gym.make("faopd_envs:AntGoal-v0", expert_reward=True, **ours)
    twin = gym.make("Ant-v5", include_cfrc_ext_in_observation=False, exclude_current_positions_from_observation=False,
                    max_episode_steps=None, **ants).unwrapped
    env.reset(seed=0)
    twin.reset(seed=0)
    task = task_of(env, faopd_envs.AntGoal)
    assert np.array_equal(twin.data.qpos, task.env.unwrapped.data.qpos)
    distance = np.linalg.norm(twin.data.qpos[:2] - task.goal)
    rng = np.random.default_rng(0)
    for _ in range(5):
        action = rng.uniform(-1, 1, 8)
        _, reward, terminated, _, info = env.step(action)
        _, twin_reward, _, _, twin_info = twin.step(action)
        progress, distance = distance - info["distance"], info["distance"]
        expected = progress / twin.dt + twin_reward - twin_info["reward_forward"]
        assert reward == pytest.approx(expected, abs=1e-9) and not terminated
    task.env.unwrapped.data.qpos[2] = 2.0  # above Ant-v5's healthy height range (0.2, 1)
    assert env.step(np.zeros(8))[2]
    plain = gym.make("faopd_envs:AntGoal-v0")  # the task itself: progress only, no early end
    plain.reset(seed=0)
    task_of(plain, faopd_envs.AntGoal).env.unwrapped.data.qpos[2] = 2.0
    _, reward, terminated, _, info = plain.step(np.zeros(8))
    assert not terminated and abs(reward) < 0.5


def test_ant_expert_success_bonus_is_paid_at_every_step_from_the_first_within_reach_on():
    """Two Ant-goal envs in lockstep, with and without the bonus: their rewards differ by nothing before the
    torso comes within 0.5 m of the goal, and by the bonus at every step from then on, even once it has left."""
    envs = [gym.make("faopd_envs:AntGoal-v0", expert_reward=True, expert_success_bonus=bonus) for bonus in (0, 3)]
    tasks = [task_of(env, faopd_envs.AntGoal) for env in envs]
    for env in envs:
        env.reset(seed=0)
    rng = np.random.default_rng(0)
    differences = []
    for step in range(6):
        if step in (2, 4):  # teleport the torso to the goal, then 3 m away from it
            for task in tasks:
                task.env.unwrapped.data.qpos[:2] = task.goal + (0.0 if step == 2 else 3.0)
        action = rng.uniform(-1, 1, 8)
        (_, plain, *_), (_, bonus, *_) = (env.step(action) for env in envs)
        differences.append(bonus - plain)
    assert differences == pytest.approx([0, 0, 3, 3, 3, 3], abs=1e-9)


@pytest.mark.parametrize("kwargs", [dict(expert_reward=True, expert_ctrl_cost=-0.1),
                                    dict(expert_reward=True, expert_ctrl_cost="0.05"),
                                    dict(expert_ctrl_cost=0.05),  # the task's own reward would never read it
                                    dict(expert_reward=True, expert_success_bonus=float("inf")),
                                    dict(expert_reward=True, expert_success_bonus=True),
                                    dict(expert_success_bonus=1.0)])
def test_ant_expert_reward_terms_refuse_what_no_run_can_use(kwargs):
    with pytest.raises(ValueError, match=next(key for key in kwargs if key != "expert_reward")):
        gym.make("faopd_envs:AntGoal-v0", **kwargs)


def initial_spread(env_id, ratio, n=25):
    """Std over resets of the quantity each task randomises initially (both noise ratios set to `ratio`)."""
    env = gym.make(env_id, init_noise_ratio=ratio, goal_noise_ratio=ratio)
    values = []
    for seed in range(n):
        obs, _ = env.reset(seed=seed)
        if "Maze2d" in env_id:  # jitter of the start and goal around their cell centres
            values.append(np.r_[obs[:2] % 1.0, obs[4:6] % 1.0] - 0.5)  # cell centres lie at k + 0.5
        elif "Fetch" in env_id:
            values.append(np.r_[obs[3:5], obs[13:15]])
        elif "Hand" in env_id:
            values.append(np.r_[obs[57:61], obs[61:65]])  # block and target quaternions
        else:
            values.append(np.r_[obs[:15], obs[29:31]])
    return float(np.std(np.array(values), axis=0).mean())


@pytest.mark.parametrize("env_id", TASKS)
def test_larger_noise_ratio_widens_initial_states(env_id):
    narrow, wide = initial_spread(env_id, 1.0), initial_spread(env_id, 2.0)
    assert wide > 1.4 * narrow, (narrow, wide)


@pytest.mark.parametrize("env_id", list(TASKS) + ["Walker2d-v5"])
def test_faopd_starts_on_each_task_with_its_shipped_demonstrations(tmp_path, env_id):
    """`faopd_ppo.py --env-id <task>` runs a tiny budget on the task's default dataset (demos/{env}.npz)."""
    demo = os.path.join(ROOT, "demos", env_id.replace(":", "_") + ".npz")
    proc = run_script("faopd_ppo.py", "--env-id", env_id, "--demo-path", demo, *TINY, "--num-samples", "4",
                      "--ad-teacher-samples", "64", "--ad-teacher-steps", "2", "--disc-updates", "1",
                      "--total-timesteps", "128", "--eval-every", "0",
                      cwd=tmp_path)
    assert proc.returncode == 0, proc.stderr
    (run_dir,) = run_dirs(tmp_path)
    final = json.load(open(os.path.join(run_dir, "final.json")))
    assert final["env_id"] == env_id and 0.0 <= final["success_rate"] <= 1.0 and final["episodes"] == 2
