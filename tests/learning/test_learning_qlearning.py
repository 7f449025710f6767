"""Tabular Q-learning with Boltzmann exploration."""

import json

import numpy as np
import pytest

from controlbasis.errors import ModelError
from controlbasis.learning.qlearning import BoltzmannSchedule, QLearner, canonical_key

# A 5-state chain: "left" from 0 ends the episode with 0.8, "right" from 4 with 1.0, every
# other move is free. With gamma = 0.9: state 0 prefers left (0.8 > 0.9^4 = 0.656), state
# 1 right by a hair (0.729 > 0.9 * 0.8 = 0.72), states 2-4 right.
ACTIONS = ("left", "right")
GAMMA = 0.9
OPTIMAL = {0: "left", 1: "right", 2: "right", 3: "right", 4: "right"}


def step(state, action):
    """(next_state, reward, terminal)."""
    if action == "left":
        return (None, 0.8, True) if state == 0 else (state - 1, 0.0, False)
    return (None, 1.0, True) if state == 4 else (state + 1, 0.0, False)


def optimal_q():
    q = np.zeros((5, 2))
    for _ in range(200):
        for s in range(5):
            for a, action in enumerate(ACTIONS):
                nxt, r, done = step(s, action)
                q[s, a] = r + (0.0 if done else GAMMA * q[nxt].max())
    return q


def train(learner, rng, trials):
    for trial in range(trials):
        state = int(rng.integers(5))
        for _ in range(50):
            action = learner.choose(state, ACTIONS, rng, trial)
            nxt, reward, done = step(state, action)
            learner.update(state, action, reward, nxt, ACTIONS, done)
            if done:
                break
            state = nxt


def test_value_iteration_confirms_the_chain_optimum():
    q = optimal_q()
    assert {s: ACTIONS[int(np.argmax(q[s]))] for s in range(5)} == OPTIMAL


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_learns_the_optimal_policy_of_the_chain(seed):
    learner = QLearner(0.2, GAMMA, BoltzmannSchedule(t0=0.5, t_min=0.02, decay=0.995))
    train(learner, np.random.default_rng(seed), trials=1500)
    assert {s: learner.greedy(s, ACTIONS) for s in range(5)} == OPTIMAL
    q_star = optimal_q()
    learned = np.array([learner.q_values(s, ACTIONS) for s in range(5)])
    greedy_values = learned.max(axis=1)
    np.testing.assert_allclose(greedy_values, q_star.max(axis=1), atol=0.03)


def test_training_is_deterministic_for_a_seed():
    tables = []
    for _ in range(2):
        learner = QLearner(0.2, GAMMA, BoltzmannSchedule(0.5, 0.02, 0.99))
        train(learner, np.random.default_rng(11), trials=100)
        tables.append(learner.to_json())
    assert tables[0] == tables[1]


def test_update_is_the_q_learning_backup():
    learner = QLearner(0.5, 0.9, BoltzmannSchedule(1.0), initial_q=0.1)
    learner.update("s", "a", 0.0, "t", ["x", "y"], terminal=True)
    assert learner.q("s", "a") == pytest.approx(0.1 + 0.5 * (0.0 - 0.1))
    learner.update("t", "y", 1.0, "end", ["x"], terminal=True)  # Q(t, y) = 0.55
    error = learner.update("s", "a", 0.2, "t", ["x", "y"], terminal=False)
    target = 0.2 + 0.9 * 0.55
    assert error == pytest.approx(target - 0.05)
    assert learner.q("s", "a") == pytest.approx(0.05 + 0.5 * (target - 0.05))
    assert learner.visits[canonical_key("s")][canonical_key("a")] == 2
    assert learner.value("t") == pytest.approx(0.55)
    assert learner.value("never seen") == 0.1
    assert learner.value("t", ["x"]) == 0.1
    with pytest.raises(ValueError, match="no actions"):
        learner.update("s", "a", 0.0, "t", [], terminal=False)


def test_softmax_frequencies_match_the_boltzmann_probabilities():
    learner = QLearner(1.0, 0.0, BoltzmannSchedule(t0=0.5))
    actions = ["a", "b", "c"]
    for action, value in zip(actions, [1.0, 0.5, 0.0]):
        learner.update("s", action, value, None, [], terminal=True)
    expected = np.exp(np.array([1.0, 0.5, 0.0]) / 0.5)
    expected /= expected.sum()
    np.testing.assert_allclose(learner.probabilities("s", actions, trial=0), expected)
    rng = np.random.default_rng(5)
    n = 20000
    draws = [learner.choose("s", actions, rng, trial=0) for _ in range(n)]
    frequencies = np.array([draws.count(a) for a in actions]) / n
    np.testing.assert_allclose(frequencies, expected, atol=4 * np.sqrt(0.25 / n))


def test_softmax_is_stable_at_tiny_temperatures_and_greedy_at_zero():
    learner = QLearner(1.0, 0.0, BoltzmannSchedule(t0=1e-9))
    learner.update("s", "b", 1000.0, None, [], terminal=True)
    p = learner.probabilities("s", ["a", "b"], trial=0)
    assert np.all(np.isfinite(p)) and p.tolist() == [0.0, 1.0]
    frozen = QLearner(1.0, 0.0, BoltzmannSchedule(t0=0.0))
    rng = np.random.default_rng(0)
    assert {frozen.choose("s", ["x", "y", "z"], rng, trial=3) for _ in range(20)} == {"x"}
    assert frozen.greedy("s", ["z", "y"]) == "z"  # ties: earliest in the given order


def test_schedule_decays_to_its_floor():
    schedule = BoltzmannSchedule(t0=2.0, t_min=0.1, decay=0.5)
    assert [schedule.temperature(t) for t in range(6)] == [2.0, 1.0, 0.5, 0.25, 0.125, 0.1]
    with pytest.raises(ValueError):
        BoltzmannSchedule(t0=1.0, decay=1.5)


def test_canonical_keys_are_order_free_for_sets_and_distinguish_types():
    assert canonical_key(("T1", frozenset({2, 0}))) == '["T1",{0,2}]'
    assert canonical_key(frozenset({"B", "A"})) == canonical_key(frozenset({"A", "B"}))
    assert canonical_key(np.int64(3)) == canonical_key(3) == "3"
    keys = {canonical_key(v) for v in (1, "1", 1.0, True, None, (1,), frozenset({1}))}
    assert len(keys) == 7
    with pytest.raises(TypeError):
        canonical_key(object())


def test_json_round_trip_gives_identical_choices():
    learner = QLearner(0.3, GAMMA, BoltzmannSchedule(0.5, 0.05, 0.99), initial_q=0.25)
    train(learner, np.random.default_rng(4), trials=60)
    learner.update(("T1", frozenset({0, 1})), "T12", 1 / 3, None, [], terminal=True)
    text = json.dumps(learner.to_json())
    restored = QLearner.from_json(json.loads(text))
    assert restored.to_json() == learner.to_json()
    rng_a, rng_b = np.random.default_rng(9), np.random.default_rng(9)
    for trial in range(200):
        state = trial % 5
        assert learner.choose(state, ACTIONS, rng_a, trial) == restored.choose(
            state, ACTIONS, rng_b, trial)
    key = ("T1", frozenset({1, 0}))
    assert restored.q(key, "T12") == learner.q(key, "T12") == 0.25 + 0.3 * (1 / 3 - 0.25)


@pytest.mark.parametrize(
    "corrupt, reason",
    [
        (lambda d: d.update(format="other"), "not a controlbasis.qlearner checkpoint"),
        (lambda d: d.update(alpha=2.0), r"bad parameters: need 0 < alpha <= 1"),
        (lambda d: d["schedule"].pop("t0"), r"bad parameters: .*'t0'"),
        (lambda d: d.update(q={"0": {'"left"': "high"}}), r"'q' must map state keys to \{action key: float\}"),
        (lambda d: d.update(visits={"0": {'"left"': -1}}), r"'visits' must map state keys to \{action key: int\}"),
        # a negative count on a pair with no value: only the count check can catch it
        (lambda d: d.update(visits={"0": {'"left"': 1, '"right"': -1}}), r"'visits' must map"),
        # a string is not a boolean, though bool("false") is True
        (lambda d: d.update(double="false"), r"'double' must be true or false, got 'false'"),
        (lambda d: d.update(sample_average=1), r"'sample_average' must be true or false, got 1"),
        (lambda d: d.update(alpha=True), "the learning parameters must be finite numbers"),
        (lambda d: d["schedule"].update(t0=float("inf")), "the learning parameters must be finite numbers"),
        (lambda d: d.update(colour="red"), "unknown key 'colour'"),
        # sample averages: a value without its count restarts at step 1
        (lambda d: d.update(visits={}), r"'q' has a value of state '0' with no visit counted"),
        # a twin table for a learner that is not double
        (lambda d: d.update(twin_q={"0": {'"left"': 0.5}}), "'twin_q' is only for a double learner"),
    ],
)
def test_malformed_checkpoints_raise_model_error(corrupt, reason):
    """Each kind of corruption is refused, by the check meant for it (its message)."""
    learner = QLearner(0.3, GAMMA, BoltzmannSchedule(0.5), sample_average=True)
    learner.update(0, "left", 0.8, None, [], terminal=True)
    data = learner.to_json()
    QLearner.from_json(json.loads(json.dumps(data)))  # uncorrupted, it loads
    corrupt(data)
    with pytest.raises(ModelError, match=reason):
        QLearner.from_json(data)


def test_sample_average_steps_are_one_over_n_then_alpha():
    from controlbasis.learning.qlearning import BoltzmannSchedule, QLearner

    learner = QLearner(0.25, 1.0, BoltzmannSchedule(1.0), sample_average=True)
    for reward in (1.0, 0.0, 0.5):
        learner.update("s", "a", reward, "s", [], terminal=True)
    assert learner.q("s", "a") == 0.5  # the plain mean of 1, 0, 0.5
    learner.update("s", "a", 1.0, "s", [], terminal=True)  # 1/4 = alpha from here on
    assert learner.q("s", "a") == 0.5 + 0.25 * 0.5
    assert QLearner.from_json(learner.to_json()).sample_average


def test_polynomial_steps_are_n_to_the_minus_exponent_down_to_alpha():
    from controlbasis.learning.qlearning import BoltzmannSchedule, QLearner

    learner = QLearner(0.4, 1.0, BoltzmannSchedule(1.0), sample_average=True, step_exponent=0.6)
    value = 0.0
    for n, reward in enumerate((1.0, 0.0, 0.5, 1.0, 0.0), start=1):
        learner.update("s", "a", reward, "s", [], terminal=True)
        value += max(0.4, n**-0.6) * (reward - value)
        assert learner.q("s", "a") == pytest.approx(value, abs=1e-15)
    assert 5**-0.6 < 0.4 < 4**-0.6  # the last step was the floor alpha, the one before n^-0.6
    restored = QLearner.from_json(learner.to_json())
    assert restored.step_exponent == 0.6 and restored.table == learner.table
    for bad in (0.5, 1.2):
        with pytest.raises(ValueError, match="step_exponent"):
            QLearner(0.3, 1.0, BoltzmannSchedule(1.0), sample_average=True, step_exponent=bad)


def episode_of(learner, start, rng, trial):
    """One chain episode as update_episode's transitions."""
    transitions, state = [], start
    for _ in range(50):
        action = learner.choose(state, ACTIONS, rng, trial)
        nxt, reward, done = step(state, action)
        transitions.append((state, action, reward, nxt, ACTIONS, done))
        if done:
            return transitions
        state = nxt
    raise AssertionError("the chain episode did not end")


@pytest.mark.parametrize("seed", [0, 1])
def test_q_lambda_learns_the_optimal_policy_of_the_chain(seed):
    learner = QLearner(0.2, GAMMA, BoltzmannSchedule(t0=0.5, t_min=0.02, decay=0.995), trace_decay=0.8)
    rng = np.random.default_rng(seed)
    for trial in range(1500):
        learner.update_episode(episode_of(learner, int(rng.integers(5)), rng, trial))
    assert {s: learner.greedy(s, ACTIONS) for s in range(5)} == OPTIMAL
    np.testing.assert_allclose([learner.value(s, ACTIONS) for s in range(5)], optimal_q().max(axis=1), atol=0.03)


def test_q_lambda_targets_are_lambda_returns_cut_after_exploration():
    def learner(trace):
        q = QLearner(1.0, 0.5, BoltzmannSchedule(0.5), trace_decay=trace)
        q.table = {canonical_key(1): {'"left"': 0.2, '"right"': 0.6}, canonical_key(2): {'"right"': 0.4}}
        return q

    greedy = [(0, "right", 0.0, 1, ACTIONS, False), (1, "right", 0.0, 2, ACTIONS, False), (2, "right", 1.0, None, [], True)]
    q = learner(1.0)
    q.update_episode(greedy)
    # lambda = 1 and greedy actions: the discounted return, 0.5^2 * 1.0, from the first state.
    assert (q.q(0, "right"), q.q(1, "right"), q.q(2, "right")) == (0.25, 0.5, 1.0)
    q = learner(0.0)
    q.update_episode(greedy)
    # lambda = 0: one-step targets from the values before the episode.
    assert (q.q(0, "right"), q.q(1, "right"), q.q(2, "right")) == (0.5 * 0.6, 0.5 * 0.4, 1.0)
    exploring = [(0, "right", 0.0, 1, ACTIONS, False), (1, "left", 0.0, 0, ACTIONS, False), (0, "left", 0.8, None, [], True)]
    q = learner(1.0)
    q.update_episode(exploring)
    # "left" in state 1 was not greedy (0.2 < 0.6): the first target bootstraps on max Q(1) instead.
    assert q.q(0, "right") == 0.5 * 0.6 and q.q(1, "left") == 0.5 * 0.8
    with pytest.raises(ValueError, match="terminal"):
        q.update_episode(exploring[:2])
    assert QLearner.from_json(json.loads(json.dumps(learner(0.7).to_json()))).trace_decay == 0.7


# --- double Q-learning ----------------------------------------------------------------------


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_double_q_learns_the_optimal_policy_of_the_chain(seed):
    learner = QLearner(0.2, GAMMA, BoltzmannSchedule(t0=0.5, t_min=0.02, decay=0.995), double=True)
    train(learner, np.random.default_rng(seed), trials=1500)
    assert {s: learner.greedy(s, ACTIONS) for s in range(5)} == OPTIMAL


def test_double_q_alternates_tables_and_values_the_other_tables_choice():
    learner = QLearner(1.0, 1.0, BoltzmannSchedule(0.5), double=True)
    learner.update("t", "x", 1.0, None, [], terminal=True)  # first table: Q1(t, x) = 1
    learner.update("t", "y", 0.4, None, [], terminal=True)  # first table: Q1(t, y) = 0.4
    learner.update("t", "y", 0.6, None, [], terminal=True)  # second table: Q2(t, y) = 0.6
    assert (learner.table["\"t\""], learner.twin["\"t\""]) == ({"\"x\"": 1.0, "\"y\"": 0.4}, {"\"y\"": 0.6})
    assert learner.q("t", "x") == 0.5 and learner.q("t", "y") == 0.5  # the tables' mean
    # Q1(s, a): Q1 picks x at t, Q2 values it (untried there: initial_q 0).
    assert learner.update("s", "a", 0.0, "t", ["x", "y"], terminal=False) == 0.0
    # Q2(s, a): Q2 picks y at t, Q1 values it at 0.4.
    learner.update("s", "a", 0.0, "t", ["x", "y"], terminal=False)
    assert learner.twin["\"s\""]["\"a\""] == pytest.approx(0.4)
    assert learner.visits["\"s\""]["\"a\""] == 2


def test_double_q_sample_averages_count_each_tables_own_updates():
    """With double and sample_average, each table's n-th update of a pair steps 1/n of its
    own updates: the first table averages the odd targets, the second the even ones."""
    learner = QLearner(0.1, 1.0, BoltzmannSchedule(0.5), sample_average=True, double=True)
    for reward in (1.0, 0.0, 0.5, 1.0):
        learner.update("s", "a", reward, None, [], terminal=True)
    assert learner.table['"s"']['"a"'] == 0.75  # mean of 1.0 and 0.5
    assert learner.twin['"s"']['"a"'] == 0.5  # mean of 0.0 and 1.0
    assert learner.q("s", "a") == 0.625 and learner.visits['"s"']['"a"'] == 4


def test_double_q_removes_the_maximisation_bias():
    """Sutton and Barto's Example 6.7: from A, "right" ends with 0; "left" leads to B, whose
    ten actions all end with a reward drawn from N(-0.1, 1). Q-learning's max over B's noisy
    estimates over-values "left"; double Q-learning's does not."""
    def left_share(double, seed):
        rng = np.random.default_rng(seed)
        learner = QLearner(0.1, 1.0, BoltzmannSchedule(0.0), double=double)
        lefts = 0
        for _ in range(300):
            greedy = learner.greedy("A", ["right", "left"])
            action = greedy if rng.random() > 0.1 else ["right", "left"][int(rng.integers(2))]
            lefts += action == "left"
            if action == "right":
                learner.update("A", "right", 0.0, None, [], terminal=True)
                continue
            learner.update("A", "left", 0.0, "B", list(range(10)), terminal=False)
            b = int(rng.integers(10)) if rng.random() < 0.1 else learner.greedy("B", list(range(10)))
            learner.update("B", b, rng.normal(-0.1, 1.0), None, [], terminal=True)
        return lefts / 300

    plain = np.mean([left_share(False, seed) for seed in range(20)])
    double = np.mean([left_share(True, seed) for seed in range(20)])
    assert plain > 0.2 and double < 0.6 * plain


def test_double_q_round_trips_and_refuses_a_trace():
    learner = QLearner(0.3, 0.9, BoltzmannSchedule(0.5), double=True)
    train(learner, np.random.default_rng(5), trials=30)
    again = QLearner.from_json(json.loads(json.dumps(learner.to_json())))
    assert again.double and (again.table, again.twin, again.visits) == (learner.table, learner.twin, learner.visits)
    assert all(again.q(s, a) == learner.q(s, a) for s in range(5) for a in ACTIONS)
    with pytest.raises(ValueError, match="trace"):
        QLearner(0.3, 0.9, BoltzmannSchedule(0.5), trace_decay=0.5, double=True)


def test_a_subnormal_temperature_is_greedy_without_warnings():
    import warnings

    learner = QLearner(0.3, GAMMA, BoltzmannSchedule(0.5, 0.0, 0.7))
    learner.update(0, "left", 0.8, None, [], terminal=True)
    learner.update(0, "right", 0.2, None, [], terminal=True)
    assert 0.0 < learner.schedule.temperature(2000) < 1e-300
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        p = learner.probabilities(0, ["left", "right"], 2000)
    assert p.tolist() == [1.0, 0.0]
