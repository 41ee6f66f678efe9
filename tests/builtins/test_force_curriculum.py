"""Force-Curriculum: the latent -> budget map, the budget in training, what the curriculum is told, and
an impossible pairing refused at validate."""

import numpy as np
import pytest
import torch

from qarl_bench.api import AgentContext, Budget, Curriculum, CurriculumContext
from qarl_bench.builtins.curricula import LinearParams, LinearSchedule, SelfPacedGammaParams
from qarl_bench.builtins.force_curriculum import ForceCurriculumParams
from qarl_bench.builtins.force_curriculum.agent import ForceCurriculumAgent, budget_fraction
from qarl_bench.errors import SuiteError
from qarl_bench.suite.resolve import resolve_file
from qarl_bench.testing import PointMass

TINY = dict(hidden=(8,), batch_size=8, learning_starts=8, actor_starts=8)
HORIZON = 20


class Recorder(PointMass):
    """The point mass, noting every adversary action it is given."""

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        self.forces: list[float] = []

    def step(self, protagonist_action, adversary_action):
        self.forces.append(float(adversary_action[0]))
        return super().step(protagonist_action, adversary_action)


class Scripted(Curriculum):
    """Fixed latents each iteration; notes what it observes."""

    def __init__(self, latents):
        self.latents, self.seen = np.asarray(latents, dtype=float), []

    def sample(self, n, rng):
        return self.latents[:n].copy()

    def observe(self, values, returns):
        self.seen.append((np.asarray(values), np.asarray(returns)))

    def mean(self):
        return float(self.latents.mean())

    def log_state(self):
        return {"mean": self.mean()}

    def state_dict(self):
        return {}

    def load_state_dict(self, state):
        pass


def make_agent(curriculum=None, episodes=2, iterations=3, env=None, **params):
    env = env or (lambda: Recorder(horizon=HORIZON))
    ctx = AgentContext(spec=env().spec, make_env=env, seeds=[0, 1],
                       budget=Budget(iterations, episodes, HORIZON), curriculum=curriculum)
    return ForceCurriculumAgent(ForceCurriculumParams(**{**TINY, **params}), ctx)


def test_the_budget_map_at_the_curriculums_ends():
    params = ForceCurriculumParams()
    gamma = SelfPacedGammaParams()
    start, target = gamma.initial_shape / gamma.rate, gamma.target_shape / gamma.rate
    assert budget_fraction(start, params) == pytest.approx(0.02)
    assert budget_fraction(target, params) == 1.0
    assert budget_fraction(target / 10, params) == 1.0  # every latent below the target: all of it
    assert budget_fraction(0.06, params) == 0.0
    np.testing.assert_allclose(budget_fraction([0.0255], params), [0.51])


def test_the_self_paced_teacher_is_the_default_and_its_latents_set_the_logged_budget():
    agent = make_agent()
    assert type(agent.curricula[0]).__name__ == "SelfPacedGamma"
    logs = agent.train_iteration(0)
    for s in range(2):
        assert agent.latents[s].mean() == pytest.approx(0.05, abs=0.02)
        assert logs[s]["force/budget"] == pytest.approx(budget_fraction(agent.latents[s],
                                                                        agent.params).mean())
        assert logs[s]["curriculum/mean"] == pytest.approx(0.05)


def test_the_linear_curriculum_raises_the_budget_from_002_to_the_whole_bound():
    cctx = CurriculumContext(iterations=3, episodes_per_phase=1, gamma=0.99, horizon=HORIZON)
    agent = make_agent(curriculum=lambda: LinearSchedule(LinearParams(), cctx), episodes=1)
    budgets = [agent.train_iteration(it)[0]["force/budget"] for it in range(3)]
    np.testing.assert_allclose(budgets, [0.02, 0.51, 1.0])


@pytest.mark.parametrize("force_limit", ["clip", "scale"])
def test_the_adversary_pushes_within_its_episodes_budget(force_limit):
    latents = [0.04, 0.03]  # budgets 0.22 and 0.42
    agent = make_agent(curriculum=lambda: Scripted(latents), force_limit=force_limit)
    budget = np.repeat(budget_fraction(latents, agent.params), HORIZON)
    for it in range(3):
        agent.train_iteration(it)
        for env in agent.envs:
            env = env.env  # inside the agent's episode clock
            adversary_phase = np.array(env.forces[-4 * HORIZON : -2 * HORIZON])
            protagonist_phase = np.array(env.forces[-2 * HORIZON :])
            for forces in (adversary_phase, protagonist_phase):
                assert (np.abs(forces) <= budget + 1e-6).all()
                assert (np.abs(forces) > 0.5 * budget).any()  # it pushes, up to its budget
    stored = agent.adversary_player.buffer.data[:, :, 2]  # obs 1 + budget 1, then the action
    if force_limit == "clip":
        assert stored.abs().max() > budget.max()  # its own actions exceed the budget: clipped


def test_evaluation_gives_the_whole_budget_to_both_players():
    agent = make_agent()
    agent.train_iteration(0)
    obs = np.zeros((2, 1))
    with_budget = torch.tensor([[0.0, 1.0], [0.0, 1.0]])
    for policy, player in ((agent.protagonist(), agent.protagonist_player),
                           (agent.adversary(), agent.adversary_player)):
        expected = player.act(with_budget, None).numpy()
        np.testing.assert_allclose(policy.act(obs, deterministic=True), expected, rtol=1e-6)


def test_the_curriculum_hears_each_episodes_own_latent_when_episodes_end_early():
    # Three latents whose budgets are all 1 (below the target) and two others: the appended budget
    # alone cannot tell the first, second and last episode slots apart.
    latents = [0.0005, 0.0001, 0.02, 0.03, 0.0002]
    scripted = []

    def curriculum():
        scripted.append(Scripted(latents))
        return scripted[-1]

    agent = make_agent(curriculum=curriculum, episodes=5, iterations=1,
                       env=lambda: Recorder(horizon=HORIZON, bound=2.0, escape=1.2))
    agent.train_iteration(0)
    early = 0
    for s, curriculum_s in enumerate(scripted):
        (values, returns), = curriculum_s.seen
        expected = []
        for player in (agent.adversary_player, agent.protagonist_player):
            done = player.buffer.data[s, : player.buffer.size, -2].numpy()  # the done column
            start, t = 0, 0
            for t in range(len(done)):  # an episode ends at a termination or at the horizon
                if done[t] == 1 or t + 1 - start == HORIZON:
                    expected.append(latents[min(start // HORIZON, 4)])
                    early += done[t] == 1 and t + 1 - start < HORIZON
                    start = t + 1
        np.testing.assert_array_equal(values, expected)
        assert len(returns) == len(values)
    assert early > 0  # the case this is about did happen


def test_an_environment_without_adversary_is_refused_at_validate(tmp_path):
    suite = tmp_path / "suite.yaml"
    suite.write_text(
        "name: no-adversary\n"
        "environments:\n"
        "  - {preset: cartpole-swingup, adversary: false}\n"
        "algorithms:\n"
        "  - cat\n"
        "  - force-curriculum\n"
    )
    with pytest.raises(SuiteError) as caught:
        resolve_file(suite)
    message = str(caught.value)
    assert f"{suite}:6:5: algorithm 'force-curriculum' needs an adversary" in message
    assert len(caught.value.problems) == 1  # cat needs none


def test_it_takes_the_self_paced_teacher_by_default_and_the_linear_schedule_by_name(tmp_path):
    suite = tmp_path / "suite.yaml"
    suite.write_text(
        "name: force\nseeds: 1\nenvironments: [cartpole-swingup]\n"
        "algorithms:\n  - force-curriculum\n  - {name: force-curriculum, curriculum: linear}\n"
    )
    trials = resolve_file(suite).trials
    assert [(t.algorithm_label, t.curriculum) for t in trials] == [
        ("force-curriculum", "self-paced-gamma"), ("force-curriculum[linear]", "linear")]


def test_stored_action_executed_keeps_the_clipped_adversary_action():
    latents = [0.04, 0.03]  # budgets 0.22 and 0.42
    agent = make_agent(curriculum=lambda: Scripted(latents), stored_action="executed")
    for it in range(2):
        agent.train_iteration(it)
    buffer = agent.adversary_player.buffer
    stored = buffer.data[:, : buffer.size, 2].numpy()  # obs 1 + budget 1, then the action
    budget = buffer.data[:, : buffer.size, 1].numpy()  # the appended F / Fmax of its episode
    assert (np.abs(stored) <= budget + 1e-6).all()
    assert np.isclose(np.abs(stored), budget, atol=1e-6).any()  # clipped to the budget


def test_budget_observation_force_appends_the_force_itself():
    latents = [0.04, 0.03]
    agent = make_agent(curriculum=lambda: Scripted(latents), budget_observation="force")
    bound = agent.spec.adversary_bounds[0]
    plan = agent.plan(0)
    np.testing.assert_allclose(plan.values, budget_fraction([latents] * 2, agent.params) * bound)
    np.testing.assert_allclose(agent.protagonist_extra(), [bound, bound])


def test_curve_budget_curriculum_mean_plays_the_curve_at_the_trained_mean():
    latents = [0.04, 0.03]  # mean 0.035: budget 0.32
    agent = make_agent(curriculum=lambda: Scripted(latents), curve_budget="curriculum-mean")
    agent.train_iteration(0)
    obs = np.zeros((2, 1))
    at_mean = torch.tensor([[0.0, 0.32], [0.0, 0.32]])
    expected = agent.protagonist_player.act(at_mean, None).numpy()
    np.testing.assert_allclose(agent.curve_protagonist().act(obs, True), expected, rtol=1e-5)
    own = agent.adversary_player.act(at_mean, None).numpy()
    np.testing.assert_allclose(agent.curve_adversary().act(obs, True), np.clip(own, -0.32, 0.32),
                               rtol=1e-5)
    # the final evaluation still gives the whole bound
    whole = agent.protagonist_player.act(torch.tensor([[0.0, 1.0], [0.0, 1.0]]), None).numpy()
    np.testing.assert_allclose(agent.protagonist().act(obs, True), whole, rtol=1e-6)
    default = make_agent(curriculum=lambda: Scripted(latents))
    default.train_iteration(0)
    np.testing.assert_allclose(default.curve_protagonist().act(obs, True),
                               default.protagonist().act(obs, True))
