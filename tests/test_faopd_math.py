"""The math of faopd_ppo.py: Dist estimator, D, the reward identity, the action-target samplers against a
Gaussian joint's known conditional, a two-mode teacher."""

import contextlib
import types

import pytest
import torch

import faopd_ppo as fa
from conftest import run_script_sections


def small_args(**overrides):
    base = dict(discrim_depth=3, discrim_num_unit=64, noise_scale=0.5, temperature=0.1, num_samples=100,
                teacher_dtype="float32")
    base.update(overrides)
    return fa.Args(**base)


def brute_force_dist(teacher, x1, label, noise_scale, reduction, n_t=400, n_x0=400, seed=123):
    """E_{t,x0} ‖v(x_t, t | c) − (x1 − x0)‖² by a midpoint grid in t and many x0 draws (independent RNG)."""
    gen = torch.Generator().manual_seed(seed)
    t = ((torch.arange(n_t) + 0.5) / n_t).repeat_interleave(n_x0)
    out = []
    with torch.no_grad():
        for row in x1:
            x0 = noise_scale * torch.randn(n_t * n_x0, x1.shape[1], generator=gen)
            rows = row.expand(n_t * n_x0, -1)
            c = torch.full((len(rows),), label)
            x_t = (1 - t[:, None]) * x0 + t[:, None] * rows  # the straight path, written out again
            err = (teacher(x_t, t, c) - (rows - x0)).pow(2)
            out.append((err.sum(1) if reduction == "sum" else err.mean(1)).mean())
    return torch.stack(out)


@pytest.mark.parametrize("reduction", ["mean", "sum"])
def test_dist_estimator_matches_brute_force(reduction):
    torch.manual_seed(0)
    args = small_args()
    teacher = fa.Teacher(3, args)
    with torch.no_grad():
        teacher.net[0].weight[:, -2:] *= 30  # make the label matter, so a label mix-up would show
    x1 = torch.randn(3, 3)
    with torch.no_grad():
        d0, d1 = fa.estimate_dist(teacher, x1, 20_000, args.noise_scale, reduction)
    for label, estimate in ((0, d0), (1, d1)):
        exact = brute_force_dist(teacher, x1, label, args.noise_scale, reduction)
        assert torch.allclose(estimate, exact, rtol=0.02), (label, estimate, exact)
    assert ((d0 - d1).abs() > 0.05 * d1).all()  # the two labels are different models


def test_single_sample_dist_is_unbiased_and_crn_is_optional():
    torch.manual_seed(1)
    args = small_args()
    teacher = fa.Teacher(3, args)
    x1 = torch.randn(2, 3)
    reps = 20_000
    with torch.no_grad():
        exact = brute_force_dist(teacher, x1, 1, args.noise_scale, "mean")
        # S = 1 (the training loss' estimate), many independent repeats of each row, unstratified.
        _, d1 = fa.estimate_dist(teacher, x1.repeat_interleave(reps, 0), 1, args.noise_scale, "mean",
                                 common_random_numbers=False, stratified=False)
    assert torch.allclose(d1.view(2, reps).mean(1), exact, rtol=0.03)


def test_dist_stratifies_t_which_keeps_it_unbiased_and_cuts_its_variance():
    """A velocity field whose error depends on t alone, ‖5t − x1‖² (x0 ≈ 0): Dist is ∫₀¹ (5t − b)² dt =
    25/3 − 5b + b² per coordinate b. Drawing t_i = (i + U_i)/S keeps the mean and shrinks the spread far below
    S independent draws'."""
    field = lambda x_t, t, c: 5 * t[:, None].expand_as(x_t)
    x1 = torch.tensor([[0.5, 2.0]])
    exact = (25 / 3 - 5 * x1 + x1**2).mean()
    torch.manual_seed(9)
    stratified = torch.stack([fa.estimate_dist(field, x1, 10, 1e-6, "mean")[1] for _ in range(2000)])
    independent = torch.stack([fa.estimate_dist(field, x1, 10, 1e-6, "mean", stratified=False)[1]
                               for _ in range(2000)])
    assert abs(stratified.mean() - exact) < 0.01 and abs(independent.mean() - exact) < 0.2
    assert stratified.var() < 0.05 * independent.var(), (stratified.var(), independent.var())


def test_discriminator_and_reward_identity():
    torch.manual_seed(2)
    dist0, dist1, tau = torch.rand(1000) * 3, torch.rand(1000) * 3, 0.1
    # D as the paper writes it: a temperature-scaled softmax over negative distances (Eq. D).
    d_softmax = torch.softmax(torch.stack([-dist1 / tau, -dist0 / tau], 1).double(), 1)[:, 0]
    logit = fa.discriminator_logit(dist0, dist1, tau)
    assert torch.allclose(torch.sigmoid(logit.double()), d_softmax, atol=1e-12)
    # r = log D − log(1 − D) = (Dist0 − Dist1) / τ (Eq. reward_eq); compare where D is not saturated.
    ok = (d_softmax > 1e-9) & (d_softmax < 1 - 1e-9)
    reward = torch.log(d_softmax) - torch.log1p(-d_softmax)
    assert torch.allclose(reward[ok], ((dist0 - dist1) / tau).double()[ok], atol=1e-6)
    # Smaller Dist to the expert branch → larger D → higher reward.
    assert fa.discriminator_logit(torch.tensor(1.0), torch.tensor(0.2), tau) > 0


def test_teacher_loss_is_bce_of_d_plus_expert_flow_matching():
    torch.manual_seed(3)
    args = small_args(train_num_samples=1, expert_loss_rate=0.0)
    teacher = fa.Teacher(3, args)
    xe, xa = torch.randn(64, 3), torch.randn(64, 3) + 2
    torch.manual_seed(4)
    loss, stats = fa.teacher_loss(teacher, xe, xa, args, state_dim=2, fit_conditional=False)
    torch.manual_seed(4)  # the same draws again, by hand
    d0, d1 = fa.estimate_dist(teacher, torch.cat([xe, xa]), 1, args.noise_scale, args.dist_reduction)
    d0e, d1e, d0a, d1a = d0[:64], d1[:64], d0[64:], d1[64:]
    De, Da = torch.sigmoid((d0e - d1e) / args.temperature), torch.sigmoid((d0a - d1a) / args.temperature)
    manual = -(torch.log(De).mean() + torch.log(1 - Da).mean())
    assert torch.allclose(loss, manual, rtol=1e-4)
    args.expert_loss_rate = 1.0
    torch.manual_seed(4)
    loss_fm, _ = fa.teacher_loss(teacher, xe, xa, args, state_dim=2, fit_conditional=False)
    assert torch.allclose(loss_fm - loss, d1e.mean(), rtol=1e-4)
    args.agent_loss_rate = 0.5  # the c=1 flow-matching loss on agent pairs too, at its own weight
    torch.manual_seed(4)
    loss_agent, _ = fa.teacher_loss(teacher, xe, xa, args, state_dim=2, fit_conditional=False)
    assert torch.allclose(loss_agent - loss_fm, 0.5 * d1a.mean(), rtol=1e-4)
    args.agent_loss_rate, args.train_num_samples = 0.0, 4  # Dist of the training loss over 4 draws of (t, x0)
    torch.manual_seed(4)
    loss_s4, _ = fa.teacher_loss(teacher, xe, xa, args, state_dim=2, fit_conditional=False)
    torch.manual_seed(4)
    d0, d1 = fa.estimate_dist(teacher, torch.cat([xe, xa]), 4, args.noise_scale, args.dist_reduction)
    De, Da = (torch.sigmoid((d0[:64] - d1[:64]) / args.temperature),
              torch.sigmoid((d0[64:] - d1[64:]) / args.temperature))
    assert torch.allclose(loss_s4, -(torch.log(De).mean() + torch.log(1 - Da).mean()) + d1[:64].mean(), rtol=1e-4)
    args.train_num_samples = 1
    # The conditional sampler's flow of a | s adds its own term on expert pairs: by hand, the action part on its
    # straight path with the state clean (t_s = 1), scored on the action coordinates only.
    torch.manual_seed(4)
    loss_cond, stats = fa.teacher_loss(teacher, xe, xa, args, state_dim=2, fit_conditional=True)
    torch.manual_seed(4)
    fa.estimate_dist(teacher, torch.cat([xe, xa]), 1, args.noise_scale, args.dist_reduction)  # same draws
    t = torch.rand(64)
    a0 = args.noise_scale * torch.randn(64, 1)
    x_t = torch.cat([xe[:, :2], (1 - t[:, None]) * a0 + t[:, None] * xe[:, 2:]], 1)
    v = teacher(x_t, t, torch.ones(64), t_state=torch.ones(64))[:, 2:]
    by_hand = (v - (xe[:, 2:] - a0)).pow(2).mean()
    assert torch.allclose(loss_cond - loss_fm, by_hand, rtol=1e-4)
    assert abs(stats["fm_expert_conditional"] - by_hand.item()) < 1e-4


@pytest.mark.parametrize("sampler", ["conditional", "inpaint"])
def test_samplers_return_the_given_state_exactly(sampler):
    torch.manual_seed(5)
    args = small_args()
    teacher = fa.Teacher(5, args)
    states = torch.randn(300, 3) * 2
    out = fa.generate(teacher, 7, args.noise_scale, states=states, x_dim=5, chunk_size=128, sampler=sampler)
    assert out.shape == (300, 5)
    assert torch.equal(out[:, :3], states)
    assert torch.isfinite(out[:, 3:]).all() and out[:, 3:].std() > 0


class TimeOnlyField(torch.nn.Module):
    """v(x, t) = 2t in every coordinate: K Euler steps from x0 at t = 0, 1/K, …, (K−1)/K move each coordinate by
    Σ_k 2(k/K)/K = (K − 1)/K (the exact flow would move it by 1)."""

    def forward(self, x_t, t, c, t_state=None):
        return 2 * t[:, None].expand_as(x_t)


@pytest.mark.parametrize("sampler", ["joint", "conditional", "inpaint"])
def test_the_teacher_sampler_takes_k_euler_steps_from_t_0(sampler):
    K, noise = 4, 1e-6
    states = None if sampler == "joint" else torch.full((50, 2), 0.3)
    out = fa.generate(TimeOnlyField(), K, noise, states=states, num_samples=50, x_dim=3,
                      sampler="conditional" if sampler == "joint" else sampler)
    moved = out[:, 2:] if states is not None else out
    assert torch.allclose(moved, torch.full_like(moved, (K - 1) / K), atol=1e-4), moved[0]


class GaussianOracle(torch.nn.Module):
    """The exact velocity fields of a Gaussian joint x1 = (s, a) ~ N(μ, Σ) with source N(0, σ0²I) on the straight
    path, written from the Gaussian identities and not from faopd_ppo: v(x, t) = E[x1 − x0 | x_t = x]
    = μ + (tΣ − (1−t)σ0²I) C_t⁻¹ (x − tμ), C_t = (1−t)²σ0²I + t²Σ; with t_s = 1 the same for a | s, whose
    mean is μ_a + Σ_as Σ_ss⁻¹ (s − μ_s) and covariance Σ_aa − Σ_as Σ_ss⁻¹ Σ_sa."""

    def __init__(self, mu, cov, s_dim, sigma0):
        super().__init__()
        self.mu, self.cov, self.k, self.sigma0 = mu.double(), cov.double(), s_dim, sigma0

    @staticmethod
    def field(x, t, mu, cov, sigma0):
        """Rows of x at times t, target means mu (one per row, or shared), one covariance."""
        eye, mu = torch.eye(cov.shape[0], dtype=torch.float64), mu.expand_as(x)
        out = torch.empty_like(x)
        for value in t.unique():
            rows = t == value
            c_t = (1 - value) ** 2 * sigma0 ** 2 * eye + value ** 2 * cov
            gain = (value * cov - (1 - value) * sigma0 ** 2 * eye) @ torch.linalg.inv(c_t)
            out[rows] = mu[rows] + (x[rows] - value * mu[rows]) @ gain.T
        return out

    def forward(self, x_t, t, c, t_state=None):
        x, t, k = x_t.double(), t.double(), self.k
        if t_state is None:
            return self.field(x, t, self.mu, self.cov, self.sigma0).float()
        assert torch.all(t_state == 1)
        gain = self.cov[k:, :k] @ torch.linalg.inv(self.cov[:k, :k])
        cond_mean = self.mu[k:] + (x[:, :k] - self.mu[:k]) @ gain.T
        cond_cov = self.cov[k:, k:] - gain @ self.cov[:k, k:]
        out = torch.zeros_like(x)
        out[:, k:] = self.field(x[:, k:], t, cond_mean, cond_cov, self.sigma0)
        return out.float()


def conditional_fit(states, actions):
    """Least-squares slope of a on s (1-d) and the residual std."""
    s, a = states[:, 0].double(), actions[:, 0].double()
    slope = ((s - s.mean()) * (a - a.mean())).mean() / s.var(unbiased=False)
    residual = a - a.mean() - slope * (s - s.mean())
    return slope.item(), residual.std().item()


def test_conditional_sampler_samples_a_given_s_and_inpainting_does_not():
    """With a perfect teacher (the exact fields of a Gaussian joint, correlation 0.8), the conditional sampler's
    targets have the true conditional's slope (within 5 %) and std (within 10 %); replacement inpainting's do not."""
    torch.manual_seed(12)
    cov = torch.tensor([[1.0, 0.8], [0.8, 1.0]])
    oracle = GaussianOracle(torch.tensor([0.3, -0.2]), cov, 1, sigma0=0.5)
    states = 0.3 + torch.randn(1500, 1)
    true_slope, true_std = 0.8, 0.6  # Σ_as/Σ_ss and sqrt(1 − 0.8²)
    cond = fa.generate(oracle, 100, 0.5, states=states, x_dim=2, sampler="conditional")
    slope, std = conditional_fit(states, cond[:, 1:])
    assert abs(slope / true_slope - 1) < 0.05 and abs(std / true_std - 1) < 0.10, (slope, std)
    inpaint = fa.generate(oracle, 100, 0.5, states=states, x_dim=2, sampler="inpaint")
    slope_inpaint, _ = conditional_fit(states, inpaint[:, 1:])
    assert slope_inpaint / true_slope < 0.85, slope_inpaint  # the bias the conditional sampler removes


def test_trained_teacher_samples_a_given_s():
    """faopd_ppo's own loss, fit to a Gaussian joint (expert) against a shifted one (agent): the conditional
    sampler reproduces the known a | s (slope within 5 %, std within 10 %)."""
    torch.manual_seed(13)
    gen = torch.Generator().manual_seed(14)
    args = small_args(discrim_num_unit=128, ad_sampler="conditional")
    chol = torch.linalg.cholesky(torch.tensor([[1.0, 0.8], [0.8, 1.0]]))
    teacher = fa.Teacher(2, args)
    opt = torch.optim.Adam(teacher.parameters(), lr=1e-3)
    for _ in range(2500):
        expert = torch.randn(256, 2, generator=gen) @ chol.T
        agent = torch.randn(256, 2, generator=gen) + torch.tensor([0.0, 1.5])
        loss, _ = fa.teacher_loss(teacher, expert, agent, args, state_dim=1, fit_conditional=True)
        opt.zero_grad()
        loss.backward()
        opt.step()
    states = torch.randn(3000, 1, generator=gen).clamp(-2, 2)
    actions = fa.generate(teacher, 50, args.noise_scale, states=states, x_dim=2, sampler="conditional")[:, 1:]
    slope, std = conditional_fit(states, actions)
    assert abs(slope / 0.8 - 1) < 0.05 and abs(std / 0.6 - 1) < 0.10, (slope, std)


def two_mode_batch(n, gen, anti=False):
    """Modes at (−1, −1) and (1, 1) (anti=True: (−1, 1) and (1, −1)), std 0.1, equal weights."""
    s = torch.where(torch.rand(n, generator=gen) < 0.5, -1.0, 1.0)
    a = -s if anti else s
    return torch.stack([s, a], 1) + 0.1 * torch.randn(n, 2, generator=gen)


@pytest.fixture(scope="module")
def two_mode_teacher():
    """A teacher fit, with faopd_ppo's own loss, on expert = two diagonal modes, agent = the anti-diagonal."""
    torch.manual_seed(6)
    gen = torch.Generator().manual_seed(7)
    args = small_args(discrim_num_unit=128, discrim_depth=3)
    teacher = fa.Teacher(2, args)
    opt = torch.optim.Adam(teacher.parameters(), lr=2e-3)
    for _ in range(1500):
        loss, _ = fa.teacher_loss(teacher, two_mode_batch(256, gen), two_mode_batch(256, gen, anti=True), args,
                                  state_dim=1, fit_conditional=True)
        opt.zero_grad()
        loss.backward()
        opt.step()
    return teacher, args


def test_two_mode_teacher_generates_both_modes(two_mode_teacher):
    teacher, args = two_mode_teacher
    torch.manual_seed(8)
    x = fa.generate(teacher, 100, args.noise_scale, num_samples=4000, x_dim=2)
    near_a = ((x - torch.tensor([-1.0, -1.0])).norm(dim=1) < 0.4).float().mean().item()
    near_b = ((x - torch.tensor([1.0, 1.0])).norm(dim=1) < 0.4).float().mean().item()
    assert near_a + near_b > 0.85, (near_a, near_b)
    assert 0.3 < near_a / (near_a + near_b) < 0.7, (near_a, near_b)  # both modes, roughly equal weight
    # Both samplers condition on the state: s = −1 gives a ≈ −1, s = +1 gives a ≈ +1 (an average would give 0).
    states = torch.cat([torch.full((500, 1), -1.0), torch.full((500, 1), 1.0)])
    for sampler in ("conditional", "inpaint"):
        a = fa.generate(teacher, 100, args.noise_scale, states=states, x_dim=2, sampler=sampler)[:, 1]
        assert (a[:500] < 0).float().mean() > 0.9 and (a[500:] > 0).float().mean() > 0.9, sampler
        assert a[:500].mean() < -0.6 and a[500:].mean() > 0.6, sampler


def test_two_mode_teacher_scores_in_distribution_above_out_of_distribution(two_mode_teacher):
    teacher, args = two_mode_teacher
    gen = torch.Generator().manual_seed(9)
    torch.manual_seed(9)
    x_in, x_out = two_mode_batch(500, gen), two_mode_batch(500, gen, anti=True)
    d0_in, d1_in = fa.estimate_dist_chunked(teacher, x_in, args)
    d0_out, d1_out = fa.estimate_dist_chunked(teacher, x_out, args)
    reward_in = fa.discriminator_logit(d0_in, d1_in, args.temperature)
    reward_out = fa.discriminator_logit(d0_out, d1_out, args.temperature)
    assert (d1_in.mean() < d1_out.mean()) and (reward_in.mean() > reward_out.mean() + 1.0)
    assert (reward_in > reward_out.median()).float().mean() > 0.9


def test_the_rewards_dist_follows_dist_reduction():
    """The rollout's Dist (estimate_dist_chunked, as the reward takes it) with --dist-reduction sum is the mean
    times the joint dimension, for the same draws."""
    torch.manual_seed(12)
    teacher = fa.Teacher(5, small_args())
    x = torch.randn(40, 5)
    estimates = {}
    for reduction in ("mean", "sum"):
        torch.manual_seed(13)
        estimates[reduction] = fa.estimate_dist_chunked(teacher, x, small_args(dist_reduction=reduction))
    (mean0, mean1), (sum0, sum1) = estimates["mean"], estimates["sum"]
    assert torch.allclose(sum0, 5 * mean0, rtol=1e-5) and torch.allclose(sum1, 5 * mean1, rtol=1e-5)
    assert not torch.allclose(mean0, mean1)


def test_bfloat16_inference_matches_float32():
    torch.manual_seed(10)
    args = small_args()
    teacher = fa.Teacher(4, args)
    x = torch.randn(64, 4)
    torch.manual_seed(11)
    d32 = fa.estimate_dist_chunked(teacher, x, args)
    args.teacher_dtype = "bfloat16"
    torch.manual_seed(11)
    d16 = fa.estimate_dist_chunked(teacher, x, args)
    assert d16[0].dtype == torch.float32
    assert torch.allclose(d32[0], d16[0], rtol=0.03) and torch.allclose(d32[1], d16[1], rtol=0.03)
    assert not torch.equal(d32[0], d16[0])  # each computed in its own dtype (bfloat16's 8-bit mantissa rounds)



@pytest.mark.parametrize("arch", ["mlp", "resnet"])
def test_label_repeat_widens_the_teachers_label_input(arch):
    """--label-repeat k feeds the one-hot label k times (the reference's weighting of the label in the input):
    the input layer is 2(k − 1) columns wider, and with the label's weights of one copy zeroed the label still
    moves the output through the others."""
    widths = {}
    for k in (1, 3):
        teacher = fa.Teacher(5, small_args(label_repeat=k, teacher_arch=arch))
        first = teacher.net[0] if arch == "mlp" else teacher.inp
        widths[k] = first.in_features
        if k == 3:
            with torch.no_grad():
                first.weight[:, -6:-4] = 0.0  # the first copy of the label
            x, t = torch.randn(4, 5), torch.rand(4)
            assert not torch.allclose(teacher(x, t, torch.zeros(4)), teacher(x, t, torch.ones(4)))
    assert widths[3] - widths[1] == 4


@pytest.mark.parametrize("arch", ["mlp", "resnet"])
def test_the_teacher_takes_the_state_parts_flow_time_apart_from_the_actions(arch):
    """v_θ(x_t, t | c, t_s): t_s defaults to t (the joint flow of Dist) and, given apart (t_s = 1: the state part
    clean, the flow of a | s the action targets need), changes the output; a teacher blind to t_s would fit
    both flows as one, which the 2-d Gaussian of test_trained_teacher_samples_a_given_s does not show."""
    torch.manual_seed(0)
    teacher = fa.Teacher(5, small_args(teacher_arch=arch))
    x, t, c = torch.randn(8, 5), torch.rand(8), torch.ones(8)
    with torch.no_grad():
        joint, also_joint, clean_state = teacher(x, t, c), teacher(x, t, c, t_state=t), teacher(x, t, c, torch.ones(8))
    assert torch.equal(joint, also_joint)
    assert (joint - clean_state).abs().max() > 1e-3


def test_the_teacher_update_passes_over_the_pairs_reshuffled_after_each_pass():
    """The `teacher-update` section as written (faopd_ppo.py's; word-for-word fm_ppo's and fpo's), the teacher's
    loss replaced by a recorder: --disc-updates 15 over 40 expert and 40 rollout pairs in minibatches of 8 are three
    passes of five minibatches, each pass every pair once, in a new order each pass; each Adam step follows its own
    minibatch's zeroed gradient and backward pass (no gradient carried over)."""
    torch.manual_seed(0)
    obs_dim, act_dim, num_steps, num_envs = 2, 1, 5, 8
    seen, calls = [], []

    def recording_loss(teacher, x_expert, x_agent, args, state_dim, fit_conditional):
        seen.append((x_expert[:, 0].tolist(), x_agent[:, 0].tolist()))  # column 0: the pair's id
        leaf = torch.zeros((), requires_grad=True)
        leaf.register_hook(lambda grad: calls.append("backward"))
        return leaf * 1.0, {}

    args = types.SimpleNamespace(absorbing=True, reward_update_freq=1, disc_batch_size=8, disc_updates=15,
                                 temperature=0.1)
    raw_obs = torch.arange(100.0, 140.0).repeat_interleave(obs_dim).view(num_steps, num_envs, obs_dim)
    expert_obs = torch.arange(40.0).repeat_interleave(obs_dim).view(40, obs_dim)
    optimizer = types.SimpleNamespace(zero_grad=lambda: calls.append("zero_grad"), step=lambda: calls.append("step"))
    writer = types.SimpleNamespace(add_scalar=lambda *a: None)
    run_script_sections(
        "faopd_ppo.py", fa, "teacher-update", "teacher-update", args=args, raw_obs=raw_obs, obs_dim=obs_dim,
        act_dim=act_dim, env_actions=torch.zeros(num_steps, num_envs, act_dim), terms=torch.zeros(num_steps, num_envs),
        agent=types.SimpleNamespace(normalize=lambda x: torch.as_tensor(x, dtype=torch.float32)),
        teacher_input=lambda s, a: torch.cat([s, torch.zeros(len(s), 1), a], 1), iteration=1,
        expert_obs=expert_obs, expert_actions=torch.zeros(40, act_dim), absorbing_pair=torch.zeros(1, 4),
        num_expert_terminations=0, device="cpu", writer=writer, teacher_loss=recording_loss, teacher=None,
        state_dim=obs_dim + 1, teacher_fits_conditional=False, stop=None, teacher_optimizer=optimizer,
        global_step=0, estimate_dist_chunked=lambda teacher, x, args: (torch.zeros(len(x)), torch.zeros(len(x))),
        teacher_autocast=lambda args, device: contextlib.nullcontext())
    assert len(seen) == 15 and calls == ["zero_grad", "backward", "step"] * 15
    for side, ids in ((0, set(range(40))), (1, set(range(100, 140)))):
        passes = [sum((seen[5 * p + j][side] for j in range(5)), []) for p in range(3)]
        assert all(sorted(order) == sorted(ids) for order in passes), "a pass misses or repeats pairs"
        assert len({tuple(order) for order in passes}) == 3, "the passes repeat an order"


class LabelBlindTeacher(torch.nn.Module):
    """A velocity field that ignores the label c (and records how many rows each pass takes)."""

    def __init__(self):
        super().__init__()
        self.layer = torch.nn.Linear(3, 3)
        self.rows = []

    def forward(self, x_t, t, c, t_state=None):
        self.rows.append(len(x_t))
        return self.layer(x_t) * t[:, None]


def test_the_reward_pass_takes_chunks_of_chunk_size_rows_and_common_draws_for_both_labels():
    """estimate_dist_chunked, with the reward's flags: no teacher pass exceeds --chunk-size rows (S samples × 2
    labels per state); with --common-random-numbers both labels see the same (t, x0) draws, so a label-blind teacher
    has Dist0 = Dist1 exactly, and without them it does not."""
    x = torch.randn(50, 3)
    for crn in (True, False):
        torch.manual_seed(0)
        teacher = LabelBlindTeacher()
        args = small_args(num_samples=4, chunk_size=16, common_random_numbers=crn)
        dist0, dist1 = fa.estimate_dist_chunked(teacher, x, args)
        assert max(teacher.rows) <= 16 and sum(teacher.rows) == 50 * 4 * 2
        assert torch.equal(dist0, dist1) == crn
    # The teacher's loss draws them likewise: with common draws D = 1/2 for every pair, so the BCE is 2 log 2.
    for crn in (True, False):
        args = small_args(train_num_samples=1, expert_loss_rate=0.0, common_random_numbers=crn)
        _, stats = fa.teacher_loss(LabelBlindTeacher(), x[:25], x[25:], args, state_dim=2, fit_conditional=False)
        assert (abs(stats["bce"] - 2 * torch.log(torch.tensor(2.0)).item()) < 1e-6) == crn
