"""The paper's four goal tasks on gymnasium / gymnasium-robotics, reachable from every script as
`--env-id faopd_envs:<Id>` (gymnasium imports this module, which registers them):

    faopd_envs:Maze2d-v0      point mass in PointMaze_Medium: random start and goal cells, 400 steps
    faopd_envs:FetchPick-v0   Fetch pick-and-place, object near the gripper, goal in the air, 50 steps
    faopd_envs:HandRotate-v0  Shadow hand, rotate the block about z to a target yaw, 50 steps
    faopd_envs:AntGoal-v0     Ant (no early termination) walks to a goal 5 m away, 100 steps

Every task takes `init_noise_ratio` and `goal_noise_ratio` (1.0 = the demonstrations' setting) as
constructor kwargs (`--env-kwargs '{"init_noise_ratio": 1.5, "goal_noise_ratio": 1.5}'`), reports
`info["success"]` at every step, and has a flat Box observation. README "Tasks" gives each definition.
"""

import contextlib
import os

import gymnasium as gym
import numpy as np
from gymnasium import spaces

MEDIUM_MAZE = [  # gymnasium_robotics.envs.maze.maps.MEDIUM_MAZE (D4RL maze2d-medium); 1 = wall
    [1, 1, 1, 1, 1, 1, 1, 1],
    [1, 0, 0, 1, 1, 0, 0, 1],
    [1, 0, 0, 1, 0, 0, 0, 1],
    [1, 1, 0, 0, 0, 1, 1, 1],
    [1, 0, 0, 1, 0, 0, 0, 1],
    [1, 0, 1, 0, 0, 1, 0, 1],
    [1, 0, 0, 0, 1, 0, 0, 1],
    [1, 1, 1, 1, 1, 1, 1, 1],
]


def check_ratios(init_noise_ratio, goal_noise_ratio):
    """The noise ratios scale the start and goal ranges (README "Tasks"): a negative one is a typo, not a range."""
    for name, value in (("init_noise_ratio", init_noise_ratio), ("goal_noise_ratio", goal_noise_ratio)):
        if not (isinstance(value, (int, float)) and 0 <= value < np.inf):
            raise ValueError(f"{name} is {value!r}; it must be a number ≥ 0")


def maze_cells(coverage=1.0, cell_seed=0):
    """The free cells start and goal cells are drawn from: the first round(coverage · n) of a fixed
    permutation of all free cells, so that the 25 % set lies inside the 50 % set, and so on."""
    if not (isinstance(coverage, (int, float)) and 0 < coverage <= 1):
        raise ValueError(f"coverage is {coverage!r}; it must be a fraction of the cells in (0, 1]")
    free = [(i, j) for i, row in enumerate(MEDIUM_MAZE) for j, v in enumerate(row) if v == 0]
    order = np.random.default_rng(cell_seed).permutation(len(free))
    n = max(2, int(round(coverage * len(free))))
    return [free[k] for k in order[:n]]


class Maze2d(gym.Env):
    """D4RL maze2d-medium on gymnasium-robotics' point mass: start and goal in distinct random cells of
    `maze_cells(coverage)`, each jittered by U(±0.1·ratio) per coordinate. Observation (6): position (2),
    velocity (2), goal (2). Success: within 0.5 of the goal; the episode ends there (reward 1, else 0)."""

    metadata = {"render_modes": ["rgb_array"], "render_fps": 10}
    success_radius, jitter = 0.5, 0.1

    def __init__(self, init_noise_ratio=1.0, goal_noise_ratio=1.0, coverage=1.0, cell_seed=0, render_mode=None):
        from gymnasium_robotics.envs.maze.point_maze import PointMazeEnv

        check_ratios(init_noise_ratio, goal_noise_ratio)
        self.maze_env = PointMazeEnv(maze_map=MEDIUM_MAZE, render_mode=render_mode, continuing_task=True)
        # gymnasium-robotics 1.4 writes the maze's MuJoCo XML into the temp folder and never deletes it (7 kB per
        # env, thousands per grid); the model is loaded by now, so the file can go.
        with contextlib.suppress(OSError):
            os.remove(self.maze_env.tmp_xml_file_path)
        self.init_noise_ratio, self.goal_noise_ratio = init_noise_ratio, goal_noise_ratio
        self.cells = maze_cells(coverage, cell_seed)
        self.action_space = self.maze_env.action_space
        self.observation_space = spaces.Box(-np.inf, np.inf, (6,), np.float64)
        self.render_mode = render_mode

    def cell_xy(self, cell):
        return self.maze_env.maze.cell_rowcol_to_xy(np.array(cell)).astype(np.float64)

    def reset(self, *, seed=None, options=None):
        super().reset(seed=seed)
        options = options or {}
        self.maze_env.reset(seed=int(self.np_random.integers(2**31)))
        picks = self.np_random.choice(len(self.cells), size=2, replace=False)
        start_cell = options.get("start_cell", self.cells[picks[0]])
        goal_cell = options.get("goal_cell", self.cells[picks[1]])
        jitter = lambda ratio: self.np_random.uniform(-self.jitter * ratio, self.jitter * ratio, size=2)  # noqa
        self.goal = self.cell_xy(goal_cell) + jitter(self.goal_noise_ratio)
        self.maze_env.goal = self.goal.copy()
        self.maze_env.update_target_site_pos()
        point = self.maze_env.point_env
        point.set_state(np.r_[self.cell_xy(start_cell) + jitter(self.init_noise_ratio)], np.zeros(2))
        self.start_cell, self.goal_cell = tuple(start_cell), tuple(goal_cell)
        obs = self._obs()
        return obs, {"success": self._success(obs)}

    def _obs(self):
        point = self.maze_env.point_env
        return np.concatenate([point.data.qpos[:2], point.data.qvel[:2], self.goal]).astype(np.float64)

    def _success(self, obs):
        return bool(np.linalg.norm(obs[:2] - self.goal) <= self.success_radius)

    def step(self, action):
        self.maze_env.point_env.step(np.asarray(action, dtype=np.float64))
        obs = self._obs()
        success = self._success(obs)
        return obs, float(success), success, False, {"success": success}

    def render(self):
        return self.maze_env.render()

    def close(self):
        self.maze_env.close()


def _fetch_pick_class():
    from gymnasium_robotics.envs.fetch.pick_and_place import MujocoFetchPickAndPlaceEnv

    class FetchPickBase(MujocoFetchPickAndPlaceEnv):
        """Pick-and-place with the reference's object and goal distributions (see FetchPick)."""

        def __init__(self, init_noise_ratio=1.0, goal_noise_ratio=1.0, **kwargs):
            self.init_noise_ratio, self.goal_noise_ratio = init_noise_ratio, goal_noise_ratio
            super().__init__(reward_type="sparse", **kwargs)

        def _reset_sim(self):
            self._mujoco.mj_resetData(self.model, self.data)
            self.data.time = self.initial_time
            self.data.qpos[:] = np.copy(self.initial_qpos)
            self.data.qvel[:] = np.copy(self.initial_qvel)
            r = self.init_noise_ratio
            offset = np.array([self.np_random.uniform(-0.05 * r, 0.05 * r), self.np_random.uniform(0.0, 0.04 * r)])
            object_qpos = self._utils.get_joint_qpos(self.model, self.data, "object0:joint")
            object_qpos[:2] = self.initial_gripper_xpos[:2] + np.array([0.0, 0.1]) + offset
            self._utils.set_joint_qpos(self.model, self.data, "object0:joint", object_qpos)
            self._mujoco.mj_forward(self.model, self.data)
            return True

        def _sample_goal(self):
            g = self.goal_noise_ratio
            offset = np.array([self.np_random.uniform(-0.05 * g, 0.05 * g), self.np_random.uniform(-0.04 * g, 0.0)])
            goal = self.initial_gripper_xpos[:3].copy()
            goal[:2] += np.array([0.0, -0.1]) + offset
            goal[2] = self.height_offset + 0.15
            return goal

    return FetchPickBase


class _RobotGoalTask(gym.Wrapper):
    """A gymnasium-robotics goal env as a flat task: observation `flat(obs_dict)`, reward 1 on success (else 0),
    `info["success"]`, and the episode ends on success."""

    def reset(self, **kwargs):
        obs, info = self.env.reset(**kwargs)
        return self.flat(obs), {"success": bool(info.get("is_success", 0.0))}

    def step(self, action):
        obs, _, _, truncated, info = self.env.step(action)
        success = bool(info["is_success"])
        return self.flat(obs), float(success), success, truncated, {"success": success}


class FetchPick(_RobotGoalTask):
    """Fetch pick-and-place (gymnasium-robotics FetchPickAndPlace-v4's model). Object at gripper_xy + (0, 0.1)
    + (U[−0.05, 0.05]·r, U[0, 0.04]·r); goal at gripper_xy + (0, −0.1) + (U[−0.05, 0.05]·g, U[−0.04, 0]·g),
    0.15 above the table. Observation (16): gripper position (3), object position (3), object − gripper (3),
    finger positions (2), object roll and pitch (2), goal (3). Success: ‖object − goal‖ < 0.05; the episode
    ends there (reward 1, else 0)."""

    def __init__(self, init_noise_ratio=1.0, goal_noise_ratio=1.0, render_mode=None):
        check_ratios(init_noise_ratio, goal_noise_ratio)
        super().__init__(_fetch_pick_class()(init_noise_ratio, goal_noise_ratio, render_mode=render_mode))
        self.observation_space = spaces.Box(-np.inf, np.inf, (16,), np.float64)

    @staticmethod
    def flat(obs):
        o = obs["observation"]
        return np.concatenate([o[:11], o[11:13], obs["desired_goal"]])


def _hand_rotate_class():
    from gymnasium_robotics.envs.shadow_dexterous_hand.manipulate_block import MujocoHandBlockEnv
    from gymnasium_robotics.utils import rotations
    from gymnasium_robotics.envs.shadow_dexterous_hand.manipulate import quat_from_angle_and_axis

    z_axis = np.array([0.0, 0.0, 1.0])

    class HandRotateBase(MujocoHandBlockEnv):
        """Block rotation about z with the reference's initial and target yaw ranges (see HandRotate)."""

        def __init__(self, init_noise_ratio=1.0, goal_noise_ratio=1.0, **kwargs):
            self.init_noise_ratio, self.goal_noise_ratio = init_noise_ratio, goal_noise_ratio
            super().__init__(target_position="ignore", target_rotation="z", reward_type="sparse", **kwargs)

        def _reset_sim(self):
            self.data.time = self.initial_time
            self.data.qpos[:] = np.copy(self.initial_qpos)
            self.data.qvel[:] = np.copy(self.initial_qvel)
            if self.model.na != 0:
                self.data.act[:] = None
            self._mujoco.mj_forward(self.model, self.data)
            qpos = self._utils.get_joint_qpos(self.model, self.data, "object:joint").copy()
            yaw = self.np_random.uniform(-np.pi / 12, np.pi / 12) * self.init_noise_ratio
            quat = rotations.quat_mul(qpos[3:], quat_from_angle_and_axis(yaw, z_axis))
            pos = qpos[:3] + self.np_random.normal(size=3, scale=0.005)
            self._utils.set_joint_qpos(self.model, self.data, "object:joint",
                                       np.concatenate([pos, quat / np.linalg.norm(quat)]))
            for _ in range(10):  # let the block settle in the palm, as the original reset does
                self._set_action(np.zeros(20))
                self._mujoco.mj_step(self.model, self.data, nstep=self.n_substeps)
            self._mujoco.mj_forward(self.model, self.data)
            return bool(self.data.site_xpos[self._model_names._site_name2id["object:center"]][2] > 0.04)

        def _sample_goal(self):
            half = np.pi / 12 * self.goal_noise_ratio
            yaw = self.np_random.uniform(np.pi / 3 - half, np.pi / 3 + half)  # [π/4, 5π/12] at ratio 1
            pos = self._utils.get_joint_qpos(self.model, self.data, "object:joint")[:3]
            return np.concatenate([pos, quat_from_angle_and_axis(yaw, z_axis)])

    return HandRotateBase


class HandRotate(_RobotGoalTask):
    """Shadow hand, block rotation about z (HandManipulateBlockRotateZ-v1's model): initial yaw U(±π/12)·r,
    target yaw U[π/3 − π/12·g, π/3 + π/12·g] (= [π/4, 5π/12] at g = 1), position ignored. Observation (65):
    hand joint positions (24) and velocities (24), block velocity (6), block pose (7), target quaternion (4).
    Success: rotation error < 0.1 rad; the episode ends there (reward 1, else 0)."""

    def __init__(self, init_noise_ratio=1.0, goal_noise_ratio=1.0, render_mode=None):
        check_ratios(init_noise_ratio, goal_noise_ratio)
        super().__init__(_hand_rotate_class()(init_noise_ratio, goal_noise_ratio, render_mode=render_mode))
        self.observation_space = spaces.Box(-np.inf, np.inf, (65,), np.float64)

    @staticmethod
    def flat(obs):
        return np.concatenate([obs["observation"], obs["desired_goal"][3:]])


class AntGoal(gym.Wrapper):
    """Ant-v5 without early termination walks to a goal at radius 5 in direction U(π/2 ± π/2·g) (= U(0, π) at
    g = 1); joint-state reset noise 0.1·r. Observation (33): Ant's body state with its x, y (29, no contact
    forces), the goal (2), goal − torso x, y (2). Reward: progress towards the goal per step. Success: the torso
    within 0.5 m of the goal at any step so far (latched); episodes always last 100 steps.

    `expert_reward=True` is for training an expert (`ppo.py`), not the task: Ant-v5's own reward with its
    forward velocity replaced by the velocity towards the goal (progress / dt, plus its healthy reward, minus its
    control and contact costs; `expert_ctrl_cost` is its control cost's weight, Ant-v5's 0.5 by default;
    `expert_success_bonus` is added at every step from the first within the success radius on, so that arriving
    sooner pays), and the episode ends when the torso leaves Ant-v5's healthy height."""

    radius, success_radius = 5.0, 0.5

    def __init__(self, init_noise_ratio=1.0, goal_noise_ratio=1.0, expert_reward=False, expert_ctrl_cost=0.5,
                 expert_success_bonus=0.0, render_mode=None):
        check_ratios(init_noise_ratio, goal_noise_ratio)
        for name, value, default in (("expert_ctrl_cost", expert_ctrl_cost, 0.5),
                                     ("expert_success_bonus", expert_success_bonus, 0.0)):
            if not (isinstance(value, (int, float)) and not isinstance(value, bool) and 0 <= value < np.inf):
                raise ValueError(f"{name} is {value!r}; it must be a number ≥ 0")
            if value != default and not expert_reward:  # the task's reward is progress alone: it would go unread
                raise ValueError(f"{name} is part of expert_reward's reward; set expert_reward too")
        super().__init__(gym.make("Ant-v5", terminate_when_unhealthy=bool(expert_reward),
                                  ctrl_cost_weight=float(expert_ctrl_cost),
                                  include_cfrc_ext_in_observation=False,
                                  exclude_current_positions_from_observation=False,
                                  reset_noise_scale=0.1 * init_noise_ratio, render_mode=render_mode,
                                  max_episode_steps=None).unwrapped)
        self.goal_noise_ratio, self.expert_reward = goal_noise_ratio, bool(expert_reward)
        self.expert_success_bonus = float(expert_success_bonus)
        self.observation_space = spaces.Box(-np.inf, np.inf, (33,), np.float64)

    def _obs(self, ant_obs):
        return np.concatenate([ant_obs, self.goal, self.goal - ant_obs[:2]])

    def distance(self):
        return float(np.linalg.norm(self.env.unwrapped.data.qpos[:2] - self.goal))

    def reset(self, *, seed=None, options=None):
        ant_obs, _ = self.env.reset(seed=seed)
        half = np.pi / 2 * self.goal_noise_ratio
        angle = self.env.unwrapped.np_random.uniform(np.pi / 2 - half, np.pi / 2 + half)
        self.goal = self.radius * np.array([np.cos(angle), np.sin(angle)])
        self.last_distance, self.reached = self.distance(), False
        return self._obs(ant_obs), {"success": False}

    def step(self, action):
        ant_obs, _, terminated, _, info = self.env.step(action)
        distance = self.distance()
        reward, self.last_distance = self.last_distance - distance, distance
        self.reached = self.reached or distance <= self.success_radius
        if self.expert_reward:
            reward = (reward / self.env.unwrapped.dt + info["reward_survive"] + info["reward_ctrl"]
                      + info["reward_contact"] + self.expert_success_bonus * self.reached)
        return self._obs(ant_obs), reward, terminated, False, {"success": self.reached, "distance": distance}


# --- planner experts for the shipped demonstrations (no training; they use the task's structure or its
# simulator): `python collect_experts.py --env-id faopd_envs:<Id> --planner <name>` ---------------------------
def maze_planner(env):
    """Maze2d: breadth-first search over the maze's free cells from the point's cell to the goal's, then PD
    control towards the next cell's centre (the goal itself in the goal's cell)."""
    from collections import deque

    walls = np.array(MEDIUM_MAZE)
    cell_of = lambda xy: (int(np.floor(4 - xy[1])), int(np.floor(xy[0] + 4)))  # noqa: E731 (maze centred)
    centre = lambda c: np.array([c[1] + 0.5 - 4, 4 - (c[0] + 0.5)])  # noqa: E731

    def next_cell(start, goal):
        previous, queue = {start: None}, deque([start])
        while queue:
            c = queue.popleft()
            if c == goal:
                break
            for d in ((1, 0), (-1, 0), (0, 1), (0, -1)):
                n = (c[0] + d[0], c[1] + d[1])
                if walls[n] == 0 and n not in previous:
                    previous[n] = c
                    queue.append(n)
        path = [goal]
        while previous[path[-1]] is not None:
            path.append(previous[path[-1]])
        return path[-2] if len(path) > 1 else None

    def act(obs):
        pos, vel, goal = obs[:2], obs[2:4], obs[4:6]
        step = next_cell(cell_of(pos), cell_of(goal))
        target = goal if step is None else centre(step)
        return np.clip(10.0 * (target - pos) - 1.0 * vel, -1.0, 1.0)

    return act, None


def fetch_script(env):
    """FetchPick: move above the object with the gripper open, descend, close, carry the object to the goal."""

    def act(obs):
        grip, obj, rel, fingers, goal = obs[0:3], obs[3:6], obs[6:9], obs[9:11], obs[13:16]
        action = np.zeros(4)
        if np.linalg.norm(rel) < 0.02 and fingers.sum() < 0.06:  # grasped: carry
            action[:3], action[3] = 10.0 * (goal - obj), -1.0
        elif np.linalg.norm(rel) < 0.012:                         # at the object: close
            action[3] = -1.0
        elif np.linalg.norm(rel[:2]) > 0.01:                      # above it, open
            action[:3], action[3] = 10.0 * (obj + np.array([0.0, 0.0, 0.04]) - grip), 1.0
        else:                                                      # descend, open
            action[:3], action[3] = 10.0 * (obj - grip), 1.0
        return np.clip(action, -1.0, 1.0)

    return act, None


def quat_mul(a, b):
    """Hamilton product of (..., 4) quaternions (w, x, y, z)."""
    w1, x1, y1, z1 = np.moveaxis(a, -1, 0)
    w2, x2, y2, z2 = np.moveaxis(b, -1, 0)
    return np.stack([w1 * w2 - x1 * x2 - y1 * y2 - z1 * z2, w1 * x2 + x1 * w2 + y1 * z2 - z1 * y2,
                     w1 * y2 - x1 * z2 + y1 * w2 + z1 * x2, w1 * z2 + x1 * y2 - y1 * x2 + z1 * w2], -1)


def make_mppi(samples=32, horizon=8, sigma=0.5, temperature=0.05, knots=0, seed=1):
    """MPPI (model-predictive path integral control) with the simulator as its model: from the saved full
    physics state, `mujoco.rollout` plays K noisy action sequences of H env steps; the plan is their average
    weighted by exp(−cost/λ), warm-started by shifting. Costs: HandRotate, the block's rotation error (plus a
    drop penalty); AntGoal, the distance to the goal plus tilt, height and flip penalties and a small control
    cost (without the flip penalty it reaches the goal by cartwheeling). K = `samples`, H = `horizon` env steps,
    noise std `sigma` (drawn at `knots` points and interpolated, 0: per step), λ = `temperature`."""
    import mujoco
    from mujoco import rollout

    def make_act(env):
        task = env
        while not isinstance(task, (HandRotate, AntGoal)):
            if not hasattr(task, "env"):
                raise ValueError("MPPI plans on HandRotate-v0 and AntGoal-v0 only")
            task = task.env
        sim = task.unwrapped
        model, data = sim.model, sim.data
        spec = mujoco.mjtState.mjSTATE_FULLPHYSICS
        state = np.empty(mujoco.mj_stateSize(model, spec))
        rollout_data = [mujoco.MjData(model)]
        rng = np.random.default_rng(seed)
        if knots:  # linear interpolation from the knots to the steps, as an (H, knots) matrix
            grid = np.linspace(0, 1, knots)
            interp = np.stack([np.interp(np.linspace(0, 1, horizon), grid, np.eye(knots)[i]) for i in range(knots)], 1)
        plan = np.zeros((horizon, model.nu))
        rest_height = {}  # HandRotate: the block's height at reset (the drop penalty's reference)
        if isinstance(task, HandRotate):
            substeps = sim.n_substeps
            lo, hi = model.actuator_ctrlrange[:, 0], model.actuator_ctrlrange[:, 1]
            to_ctrl = lambda a: np.clip((hi + lo) / 2 + a * (hi - lo) / 2, lo, hi)  # noqa: E731 (hand_env)
            adr = model.jnt_qposadr[mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_JOINT, "object:joint")]

            def cost(qpos, actions):
                target_conj = sim.goal[3:] * np.array([1.0, -1.0, -1.0, -1.0])
                diff = quat_mul(qpos[..., adr + 3:adr + 7], np.broadcast_to(target_conj, qpos[..., :4].shape))
                angle = 2 * np.arccos(np.clip(np.abs(diff[..., 0]), 0.0, 1.0))
                drop = np.maximum(0.0, rest_height["z"] - qpos[..., adr + 2] - 0.02)
                return (angle + 50.0 * drop).sum(1)
        else:
            substeps = sim.frame_skip
            to_ctrl = lambda a: a  # noqa: E731 (Ant: ctrl = action)

            def cost(qpos, actions):
                distance = np.linalg.norm(qpos[..., :2] - task.goal, axis=-1)
                _, x, y, _ = np.moveaxis(qpos[..., 3:7], -1, 0)
                up = 1 - 2 * (x * x + y * y)  # z component of the torso's up axis
                height = qpos[..., 2]
                penalty = (1.0 - up) + 5.0 * (np.maximum(0, 0.3 - height) + np.maximum(0, height - 1.0)) \
                    + 50.0 * (up < 0.2)
                return (distance + penalty).sum(1) + 0.01 * (actions ** 2).sum((1, 2))

        def reset():
            plan[:] = 0.0
            if isinstance(task, HandRotate):
                rest_height["z"] = data.qpos[adr + 2]

        def act(obs):
            nonlocal plan
            mujoco.mj_getState(model, data, state, spec)
            if knots:
                noise = np.einsum("hn,knu->khu", interp, rng.normal(0, sigma, (samples, knots, model.nu)))
            else:
                noise = rng.normal(0, sigma, (samples, horizon, model.nu))
            noise[0] = 0.0  # the warm-started plan itself is one of the candidates
            actions = np.clip(plan[None] + noise, -1.0, 1.0)
            states, _ = rollout.rollout(model, rollout_data, state, np.repeat(to_ctrl(actions), substeps, axis=1))
            qpos = states[:, substeps - 1::substeps, 1:1 + model.nq]  # state = (time, qpos, qvel, …)
            c = cost(qpos, actions)
            weights = np.exp(-(c - c.min()) / temperature)
            plan = np.einsum("k,khu->hu", weights / weights.sum(), actions)
            action, plan = plan[0].copy(), np.concatenate([plan[1:], plan[-1:]])
            return action

        return act, reset

    return make_act


# the tasks each planner solves
PLANNER_TASKS = {"maze-planner": ("faopd_envs:Maze2d-v0",), "fetch-script": ("faopd_envs:FetchPick-v0",),
                 "mppi": ("faopd_envs:HandRotate-v0", "faopd_envs:AntGoal-v0")}


for _id, _entry, _steps in (("Maze2d-v0", Maze2d, 400), ("FetchPick-v0", FetchPick, 50),
                            ("HandRotate-v0", HandRotate, 50), ("AntGoal-v0", AntGoal, 100)):
    if _id not in gym.registry:
        gym.register(id=_id, entry_point=_entry, max_episode_steps=_steps)
