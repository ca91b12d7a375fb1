"""heurl.assess: exact measures on hand-computed tasks, corruption against sampling, V* against
Gymnasium, the CSV, bad input, and run ids that an ``assess:`` section leaves alone (docs/assess.md)."""

import csv

import gymnasium
import jax
import jax.numpy as jnp
import numpy as np
import pytest

from heurl.assess.assess import assess
from heurl.assess.reference import optimal_reference
from heurl.assess.transitions import from_table, transition_model
from heurl.heuristics.corruption import corrupt, corruption_draws
from heurl.study.file.config import heuristic_for, parse_study
from heurl.study.planning.plan import conditions, heuristic_params_for, plan_runs

GAMMA = 0.99
CORRIDOR = {"name": "FrozenLake", "desc": ["SFFG"], "max_episode_steps": 20}  # cells 0 1 2 G
LAKE = {"name": "FrozenLake", "desc": ["SFF", "FHF", "FFG"], "max_episode_steps": 20}


def study_data(env, heuristic, error_rates=(0.0,), assess=None, episodes=20, baseline=False):
    data = dict(name="t", env=env, heuristic=heuristic,
                corruption={"error_rates": list(error_rates), "no_heuristic_baseline": baseline},
                algorithms=[{"name": "qlearning", "label": "Q",
                             "hyperparameters": {"episodes": episodes, "eval_every": episodes, "gamma": GAMMA,
                                                 "eval_episodes": 2}}],
                seeds=2)
    if assess is not None:
        data["assess"] = assess
    return data


def table(values):
    return {"name": "potential_table", "values": list(map(float, values))}


def row(frame, label="study", error_rate=0.0):
    hits = frame[(frame.label == label) & np.isclose(frame.error_rate, error_rate)]
    assert len(hits) == 1
    return hits.iloc[0]


def test_corridor_measures_are_the_hand_counted_ones():
    # Corridor 0 1 2 G, actions left, down, right, up (down and up bump: stay). V(2) = 1, V(1) = g,
    # V(0) = g^2. Counted pairs (Q differ): state 0: right against each of the 3 stays; states 1 and 2:
    # every pair but (down, up): 3 + 5 + 5 = 13.
    # "Wrong goal" Phi = [0, 2, 1, 0], F = 0.99 Phi(s') - Phi(s):
    #   state 0: right 1.98 > stay 0: agrees 3 times;
    #   state 1: right -1.01, left -2, stay -0.02: (right, stay) x2 against, the other 3 agree;
    #   state 2: right -1, left 0.98, stay -0.01: all 5 against.
    wrong_goal = parse_study(study_data(CORRIDOR, table([0, 2, 1, 0])))
    r = row(assess(wrong_goal))
    assert r.disagreement == pytest.approx(7 / 13, abs=1e-12)
    assert r.silent == 0.0
    # greedy: state 0 right (optimal), state 1 the two stays (tied, neither optimal), state 2 left
    assert r.action_disagreement == pytest.approx(2 / 3, abs=1e-12)
    # Phi over states 0, 1, 2 is [0, 2, 1], V is increasing: d = [0, 1, -1], rho = 1 - 6 * 2 / (3 * 8)
    assert r.rank_correlation == pytest.approx(0.5, abs=1e-12)
    assert r.disagreement_low == r.disagreement_high == r.disagreement

    # A constant potential ties every pair: silent, never against; the greedy set is every action,
    # and of each state's 4 only the one optimal (right) is not a miss: 3/4 on average.
    flat = row(assess(parse_study(study_data(CORRIDOR, table([1, 1, 1, 1])))))
    # 0.99 * 1 - 1 = -0.01 for every move, exactly equal in float32 too
    assert (flat.disagreement, flat.silent) == (0.0, 1.0)
    assert flat.action_disagreement == pytest.approx(3 / 4)
    assert np.isnan(flat.rank_correlation)


def test_lake_values_and_a_heuristic_that_ignores_the_hole():
    # 3x3 lake, hole in the middle. V*(s) = g^(d - 1), d the moves to G avoiding the hole.
    data = study_data(LAKE, table([0, 1, 2, 1, 2, 3, 2, 3, 4]))  # Manhattan progress, blind to the hole
    config = parse_study(data)
    env = config.tasks[0].env.build()
    reference = optimal_reference(transition_model(env, "lake"), GAMMA)
    moves = {0: 4, 1: 3, 2: 2, 3: 3, 5: 1, 6: 2, 7: 1}
    for cell, d in moves.items():
        assert reference.values[cell] == pytest.approx(GAMMA ** (d - 1), abs=1e-10)
    r = row(assess(config))
    # By hand: Phi = row + col, F = 0.99 Phi(s') - Phi(s), a bump stays put, the hole (Phi 2) ends the
    # episode.
    # state 0: Q down = right = g^3 > left = up (stay) = g^4; F .99, .99 vs 0: 4 pairs, all agree.
    # state 1: Q right g^2 > up (stay) g^3 > left g^4 > down (hole) 0; F right .98, up -.01, left -1,
    #   down .98: (right, down) tie, (up, down) and (left, down) against, 3 agree: 6 pairs.
    # state 3: state 1 mirrored (its right is the hole): 6 pairs, 2 against, 1 tie.
    # state 2: Q down g > right = up (stay) g^2 > left g^3; F .97, -.02, -.02, -1.01: 5 pairs, all agree.
    # state 6: state 2 mirrored. state 5: Q down (G) 1 > right (stay) g > up g^2 > left (hole) 0;
    #   F .96, -.03, -1.02, -1.02: (up, left) tie, 5 agree: 6 pairs. state 7: state 5 mirrored.
    # Totals: 4 + 6 + 6 + 5 + 5 + 6 + 6 = 38 pairs, 4 against, 4 ties.
    assert r.disagreement == pytest.approx(4 / 38, abs=1e-12)
    assert r.silent == pytest.approx(4 / 38, abs=1e-12)
    # greedy: state 1 {down, right} (tied .98): down (the hole) misses -> 1/2; state 3 likewise 1/2;
    # states 0, 2, 5, 6, 7: greedy is optimal (0 -> right/down, both optimal). (1/2 + 1/2) / 7
    assert r.action_disagreement == pytest.approx(1 / 7, abs=1e-12)


def test_sign_flips_match_sampling_with_the_real_corruption_and_environment():
    """Slippery lake at e = 0.3: each pair's exact probability against sampled experiences, where the next
    state comes from the environment's own step and the term from the heuristic and heurl's corrupt()."""
    e = 0.3
    data = study_data(dict(LAKE, slippery=True), table([0, 1, 2, 1, 2, 3, 2, 3, 4]), error_rates=(0.0, e))
    config = parse_study(data)
    task = config.tasks[0]
    env = task.env.build()
    condition = next(c for c in conditions(config) if c.error_rate == e)
    heuristic_params = heuristic_params_for(task, config.algorithms[0].config, condition)
    heuristic = heuristic_for(task.heuristic, env, task.env)
    reference = optimal_reference(transition_model(env, "lake"), GAMMA)
    n = 4000

    def received(key, cell, action):
        _, state = env.reset(key)
        state = state.replace(inner=state.inner.replace(pos=jnp.int32(cell)), obs=jnp.int32(cell))
        step_key, draw_key = jax.random.split(key)
        _, next_state, _, terminated, *_ = env.step(step_key, state, action)
        term = heuristic.term(heuristic_params, state, next_state, terminated)
        return corrupt(corruption_draws(draw_key), term, heuristic_params)[0]

    sample = jax.jit(jax.vmap(received, in_axes=(0, None, None)))
    against, count = [], 0
    for cell in (0, 1, 2, 3, 5, 6, 7):
        q = reference.q[cell]
        for a in range(4):
            for b in range(4):
                if q[a] - q[b] > 1e-9:
                    keys_a = jax.random.split(jax.random.key(10 * cell + a), n)
                    keys_b = jax.random.split(jax.random.key(1000 + 10 * cell + b), n)
                    ta = np.asarray(sample(keys_a, cell, a), float)
                    tb = np.asarray(sample(keys_b, cell, b), float)
                    against.append(np.mean(ta < tb - 1e-9))
    sampled = float(np.mean(against))
    exact = row(assess(config), error_rate=e).disagreement
    standard_error = np.sqrt(0.25 / (n * len(against)))
    assert abs(sampled - exact) < 5 * standard_error
    assert exact > row(assess(config), error_rate=0.0).disagreement  # flips do add disagreement here


def bellman_residual(P, values, gamma):
    worst = 0.0
    for s in range(len(P)):
        best = max(sum(p * (r + (0.0 if done else gamma * values[nxt])) for p, nxt, r, done in P[s][a])
                   for a in range(len(P[s])))
        worst = max(worst, abs(best - values[s]))
    return worst


@pytest.mark.parametrize("env_id, kwargs", [("FrozenLake-v1", {"is_slippery": True}), ("Taxi-v4", {}),
                                            ("CliffWalking-v1", {})])
def test_optimal_values_solve_gymnasiums_bellman_equation(env_id, kwargs):
    gym_env = gymnasium.make(env_id, **kwargs)
    P = gym_env.unwrapped.P
    reference = optimal_reference(from_table(P, np.ones(len(P), bool)), GAMMA)
    assert bellman_residual(P, reference.values, GAMMA) < 1e-9


def test_optimal_value_is_the_optimal_policys_simulated_return():
    gym_env = gymnasium.make("FrozenLake-v1", is_slippery=True, max_episode_steps=2000)
    P = gym_env.unwrapped.P
    reference = optimal_reference(from_table(P, np.ones(len(P), bool)), GAMMA)
    policy = reference.q.argmax(1)
    returns = []
    for seed in range(3000):
        s, _ = gym_env.reset(seed=seed)
        total, discount, done = 0.0, 1.0, False
        while not done:
            s, r, terminated, truncated, _ = gym_env.step(int(policy[s]))
            total += discount * r
            discount *= GAMMA
            done = terminated or truncated
        returns.append(total)
    standard_error = np.std(returns) / np.sqrt(len(returns))
    assert abs(np.mean(returns) - reference.values[0]) < 4 * standard_error


def test_heurls_frozen_lake_model_is_gymnasiums():
    desc = ["SFFF", "FHFH", "FFFH", "HFFG"]
    config = parse_study(study_data({"name": "FrozenLake", "desc": desc, "slippery": True}, {"name": "none"}))
    ours = optimal_reference(transition_model(config.tasks[0].env.build(), "lake"), GAMMA)
    P = gymnasium.make("FrozenLake-v1", desc=desc, is_slippery=True).unwrapped.P
    theirs = optimal_reference(from_table(P, np.ones(len(P), bool)), GAMMA)
    np.testing.assert_allclose(ours.q, theirs.q, atol=1e-9)


GOOD = {"label": "good", "heuristic": table([1, 2, 3, 4])}
WRONG = {"label": "wrong goal", "heuristic": table([0, 2, 1, 0])}


def test_an_assess_section_keeps_every_stored_run_and_trains_only_its_heuristics(tmp_path, monkeypatch,
                                                                                  capsys):
    from heurl.cli import main
    from heurl.study.execution.run import run_study
    from heurl.study.storage.results import StudyResults

    # the report's route tables read a potential_table's route as a method (a bug outside heurl.assess):
    # the study's own heuristic is the path potential, which "good" copies as a table
    heuristic = {"name": "path_potential", "path": [[0, 0], [0, 1], [0, 2], [0, 3]]}
    plain = parse_study(study_data(CORRIDOR, heuristic, error_rates=(0.0, 0.5), baseline=True))
    first = run_study(plain, tmp_path, workers=1, progress=False)
    two = study_data(CORRIDOR, heuristic, error_rates=(0.0, 0.5), baseline=True,
                     assess={"heuristics": [GOOD, WRONG]})
    before = {r.run_id for r in plan_runs(plain)}
    after = {r.run_id: r for r in plan_runs(parse_study(two))}
    assert before <= set(after)
    new = [r for i, r in after.items() if i not in before]
    assert sorted({r.condition.label for r in new}) == ["good", "wrong goal"]
    assert len(new) == 2 * len(plain.seeds)  # one algorithm, two heuristics, every seed
    (tmp_path / "two.yaml").write_text(__import__("yaml").safe_dump(two))
    results = StudyResults.load(tmp_path)  # what `study run` would train next: exactly the new runs
    results.study, results.planned = parse_study(two), list(after.values())
    assert {r.run_id for r in results.planned if r.run_id not in results.stored} == {r.run_id for r in new}

    one = study_data(CORRIDOR, heuristic, error_rates=(0.0, 0.5), baseline=True,
                     assess={"heuristics": [GOOD]})
    second = run_study(parse_study(one), tmp_path, workers=1, progress=False)
    assert (second.trained, second.already_stored) == (len(plain.seeds), first.trained)

    (tmp_path / "elsewhere").mkdir()
    monkeypatch.chdir(tmp_path / "elsewhere")
    (tmp_path / "one.yaml").write_text(__import__("yaml").safe_dump(one))
    assert main(["heuristic", "assess", "../one.yaml", "--out", "..", "--csv", "assess.csv"]) == 0
    printed = capsys.readouterr().out
    assert "predicted_success_Q" in printed
    # "good" is trained: the table of how well each measure predicts follows (one heuristic: no rho yet)
    assert "How well each measure predicts" in printed and "route_disagreement" in printed
    with open("assess.csv") as f:
        rows = list(csv.DictReader(f))
    header = list(rows[0])
    assert header[:7] == ["label", "disagreement", "disagreement_low", "disagreement_high", "silent",
                          "action_disagreement", "rank_correlation"]
    for column in ("predicted_success_Q", "predicted_success_Q_low", "predicted_success_Q_high",
                   "measured_success_Q", "measured_success_Q_low", "measured_success_Q_high"):
        assert column in header
    assert [r["label"] for r in rows] == ["study", "study", "good"]
    for r in rows:
        assert float(r["predicted_success_Q_low"]) <= float(r["predicted_success_Q"]) <= float(
            r["predicted_success_Q_high"])
    # "good" is the study's own heuristic at e = 0: same disagreement, so predicted = that point's success
    assert float(rows[2]["disagreement"]) == float(rows[0]["disagreement"])
    assert float(rows[2]["predicted_success_Q"]) == float(rows[0]["measured_success_Q"])

    from heurl.report.markdown import write_report

    (tmp_path / "study.yaml").write_text(__import__("yaml").safe_dump(one))  # the stored study, now assessed
    report = write_report(tmp_path).read_text()
    section = report[report.index("## Your heuristics on the tolerance curves"):]
    assert "| good | 0 |" in section and (tmp_path / "figures" / "assessment.png").is_file()
    assert (tmp_path / "assessment.csv").is_file()


def refused(tmp_path, capsys, data, command=("heuristic", "assess"), files=None):
    """Run the command on ``data`` (a study mapping) and return its one error line; nothing may be written."""
    import yaml

    from heurl.cli import main

    for name, text in (files or {}).items():
        (tmp_path / name).write_text(text)
    (tmp_path / "s.yaml").write_text(yaml.safe_dump(data))
    extra = ["--csv", str(tmp_path / "out.csv")] if command[0] == "heuristic" else ["--no-estimate"]
    assert main([*command, str(tmp_path / "s.yaml"), *extra]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("heurl: error: "), err
    assert not (tmp_path / "out.csv").exists()
    return err[0]


@pytest.mark.parametrize("heuristics, field, words", [
    ([{"label": "Q", "heuristic": table([0, 1, 2, 3])}], "assess.heuristics[0].label", "algorithm label"),
    ([{"label": "e=0", "heuristic": table([0, 1, 2, 3])}], "assess.heuristics[0].label", "condition label"),
    ([{"label": "no heuristic", "heuristic": table([0, 1, 2, 3])}], "assess.heuristics[0].label",
     "condition"),
    ([{"label": "study", "heuristic": table([0, 1, 2, 3])}], "assess.heuristics[0].label", "study's own"),
    ([GOOD, {"label": "good", "heuristic": table([1, 1, 1, 1])}], "assess.heuristics[1].label", "earlier"),
    ([{"label": "short", "heuristic": table([0, 1, 2])}], "assess.heuristics[0].heuristic.values", "4 obs"),
])
def test_bad_assess_sections_are_refused_in_one_line(tmp_path, capsys, heuristics, field, words):
    data = study_data(CORRIDOR, table([0, 1, 2, 3]), baseline=True, assess={"heuristics": heuristics})
    line = refused(tmp_path, capsys, data)
    assert line.startswith(f"heurl: error: {field}: ") and words in line
    assert refused(tmp_path, capsys, data, ("study", "check")) == line  # study check refuses it too


def test_a_heuristic_that_reads_observations_the_task_lacks_is_refused(tmp_path, capsys):
    code = "import jax.numpy as jnp\n\n\ndef potential(obs):\n    return obs[0] + obs[1]\n"
    data = study_data(CORRIDOR, table([0, 1, 2, 3]), assess={"heuristics": [
        {"label": "pair", "heuristic": {"name": "python", "file": "pair.py", "function": "potential"}}]})
    line = refused(tmp_path, capsys, data, files={"pair.py": code})
    assert line.startswith("heurl: error: assess.heuristics[0].heuristic: ")


def test_an_optimal_reference_without_a_model_names_the_task_and_the_learned_way(tmp_path, capsys):
    data = study_data({"name": "gymnasium", "id": "CartPole-v1", "success": {"return_at_least": 100}},
                      {"name": "none"}, assess={"reference": {"name": "optimal"}})
    data["algorithms"] = [{"name": "dqn", "label": "DQN",
                           "hyperparameters": {"episodes": 10, "eval_every": 10}}]
    line = refused(tmp_path, capsys, data)
    assert line.startswith("heurl: error: assess.reference.name: task 'CartPole-v1' ") and "learned" in line


def test_a_learned_reference_names_an_algorithm_label_of_the_study(tmp_path, capsys):
    data = study_data(CORRIDOR, table([0, 1, 2, 3]), baseline=True,
                      assess={"reference": {"name": "learned", "from": "nobody"}})
    assert refused(tmp_path, capsys, data).startswith("heurl: error: assess.reference.from: 'nobody' ")


class Corridor:
    """A JAX environment of this test's own: cells 0 1 2 G, actions left (a wall at 0) and right; entering
    G pays 1 and ends the episode. No transition model: only a learned reference can assess it."""

    def __init__(self):
        from heurl.envs.core import Discrete

        self.observation_space, self.action_space, self.max_episode_steps = Discrete(4), Discrete(2), 10

    def reset(self, key):
        return jnp.int32(0), jnp.int32(0)

    def step(self, key, state, action):
        cell = jnp.clip(state + 2 * action - 1, 0, 3).astype(jnp.int32)
        done = cell == 3
        return cell, cell, done.astype(jnp.float32), done, jnp.bool_(False), {"success": done}


def test_a_learned_reference_measures_the_states_its_policy_visits():
    from heurl.assess.learned import LearnedValues, drawn_states, learned_assessment
    from heurl.envs import register

    register("assess_test_corridor", Corridor)
    data = study_data({"name": "assess_test_corridor"}, table([0, 2, 1, 0]), baseline=True,
                      assess={"reference": {"name": "learned", "from": "Q", "states": 300, "outcomes": 2}})
    config = parse_study(data)
    v_star = jnp.array([GAMMA ** 2, GAMMA, 1.0, 0.0])
    always_right = lambda params, key, obs: jnp.int32(1)  # noqa: E731  visits 0, 1, 2 once per episode
    table_value = lambda params, obs: params[obs]  # noqa: E731  each seed's params: its V by cell
    reference = LearnedValues(table_value, always_right, [v_star] * 2)
    (r,) = learned_assessment(config, config.tasks[0], config.assess, reference)
    # By hand: F = 0.99 Phi(s') - Phi(s) with Phi = [0, 2, 1, 0]; right is the better action everywhere.
    # state 0: left (wall) 0 vs right 1.98 agree; state 1: left -2 vs right -1.01 agree;
    # state 2: left 0.98 vs right -1 against. Each state is drawn about a third of the time.
    drawn = drawn_states(Corridor(), reference, 300, jax.random.split(jax.random.key(0))[0])[1]
    visits = np.bincount(np.asarray(drawn), minlength=3)
    assert r.measures.disagreement == pytest.approx(visits[2] / visits.sum(), abs=1e-12)
    assert r.measures.silent == 0.0
    assert r.measures.action_disagreement == pytest.approx(visits[2] / visits.sum(), abs=1e-12)
    assert r.low < r.measures.disagreement < r.high  # the drawn states' resamples spread it
    assert abs(r.measures.disagreement - 1 / 3) < 0.1
    # A second seed whose V(1) = 5 makes left the better action at state 2 (Q = g V(1) > 1): the seeds
    # disagree with each other, and resampling them widens the interval.
    v_odd = jnp.array([0.0, 5.0, 0.0, 0.0])
    split = LearnedValues(table_value, always_right, [v_star, v_odd])
    (wide,) = learned_assessment(config, config.tasks[0], config.assess, split)
    assert wide.high - wide.low > r.high - r.low


def test_a_learned_reference_without_stored_runs_of_its_label_is_refused(tmp_path, capsys):
    import yaml

    from heurl.cli import main
    from heurl.study.storage.store import STUDY_FILE

    data = study_data(CORRIDOR, table([0, 1, 2, 3]), baseline=True,
                      assess={"reference": {"name": "learned", "from": "Q"}})
    (tmp_path / "stored").mkdir()
    (tmp_path / "stored" / STUDY_FILE).write_text(yaml.safe_dump(data))  # a result folder with no runs yet
    (tmp_path / "s.yaml").write_text(yaml.safe_dump(data))
    csv_file = tmp_path / "out.csv"
    assert main(["heuristic", "assess", str(tmp_path / "s.yaml"), "--out", str(tmp_path / "stored"),
                 "--csv", str(csv_file)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("heurl: error: assess.reference.from: ") and "'Q'" in err[0]
    assert not csv_file.exists()
    assert main(["heuristic", "assess", str(tmp_path / "s.yaml")]) == 2  # and no --out at all
    assert capsys.readouterr().err.startswith("heurl: error: assess.reference: ")


EXAMPLES = __import__("pathlib").Path(__file__).parents[1] / "examples" / "llm_heuristics"


def test_the_language_model_heuristics_land_where_their_mistakes_put_them():
    import heurl

    fl = heurl.assess(EXAMPLES / "frozen_lake_b.yaml").set_index("label")
    assert len(fl.loc[fl.index != "study"]) == 8
    # minus the moves to the goal around the holes ranks every pair as V* = g^(moves - 1) does
    assert fl.loc["correct", "disagreement"] == 0.0 and fl.loc["correct", "rank_correlation"] == 1.0
    assert fl.loc["sign error", "disagreement"] > 0.5 > fl.loc["ignores holes", "disagreement"] > 0.0
    assert fl.loc["centre bonus", "silent"] > 0.9  # a bonus on one cell says nothing about almost every pair
    taxi = heurl.assess(EXAMPLES / "taxi.yaml").set_index("label")
    own = taxi.loc["study"].set_index("error_rate")
    assert own.disagreement.is_monotonic_increasing  # sign flips only add disagreement
    # gamma_shape scales Phi(s'_a) - Phi(s'_b) of an uncorrupted pair: the ranking cannot see it
    assert taxi.loc["correct, gamma_shape 1", "disagreement"] == own.loc[0.0, "disagreement"]
    assert taxi.loc["sign error", "disagreement"] > taxi.loc["ignores walls", "disagreement"] > own.loc[
        0.0, "disagreement"]


def test_predictiveness_is_spearmans_rho_over_the_assessed_heuristics():
    import pandas as pd

    from heurl.assess.calibration import predictiveness

    frame = pd.DataFrame({"label": ["study", "a", "b", "c", "d"], "disagreement": [0.5, 0.1, 0.2, 0.3, 0.4],
                          "silent": [0.0, 0.4, 0.1, 0.3, 0.2],
                          "measured_success_Q": [0.0, 1.0, 0.8, 0.5, 0.1]})
    rows = predictiveness(frame).set_index("measure")
    # success falls as disagreement rises, in every resample too (ties in x come with ties in y)
    assert (rows.loc["disagreement", "rho"], rows.loc["disagreement", "rho_low"]) == (-1.0, -1.0)
    # silent ranks [4, 1, 3, 2] against success ranks [4, 3, 2, 1]: d = [0, -2, 1, 1], rho = 1 - 6 * 6 / 60
    assert rows.loc["silent", "rho"] == pytest.approx(0.4)
    assert rows.loc["disagreement", "heuristics"] == 4  # the study's own row is not an assessed heuristic


class ModelledCorridor(Corridor):
    """The corridor with its documented model: P[s][a] = [(prob, next_state, reward, terminated)]."""

    def transition_model(self):
        P = {s: {a: [(1.0, min(max(s + 2 * a - 1, 0), 3), float(min(max(s + 2 * a - 1, 0), 3) == 3),
                      min(max(s + 2 * a - 1, 0), 3) == 3)] for a in (0, 1)} for s in range(3)}
        P[3] = {a: [(1.0, 3, 0.0, True)] for a in (0, 1)}
        return P


def test_a_user_environments_transition_model_gives_the_optimal_reference():
    from heurl.envs import register

    register("assess_test_modelled_corridor", ModelledCorridor)
    config = parse_study(study_data({"name": "assess_test_modelled_corridor"}, table([0, 2, 1, 0])))
    r = row(assess(config))
    # By hand (two actions, left into the wall at 0 stays): right is better everywhere; F = 0.99 Phi(s') -
    # Phi(s) with Phi = [0, 2, 1, 0]: state 0 left 0 < right 1.98, state 1 left -2 < right -1.01,
    # state 2 left 0.98 > right -1: one pair of three against, and state 2's greedy action is wrong.
    assert (r.disagreement, r.silent) == (pytest.approx(1 / 3), 0.0)
    assert r.action_disagreement == pytest.approx(1 / 3)


def test_route_disagreement_and_policy_values_by_hand(tmp_path):
    from heurl.assess import policies

    g = GAMMA
    # Corridor 0 1 2 G, start 0: the optimal policy goes right, visiting 0, 1, 2 at t = 0, 1, 2.
    config = parse_study(study_data(CORRIDOR, table([0, 2, 1, 0])))
    model = transition_model(config.tasks[0].env.build(), "corridor")
    reference = optimal_reference(model, g)
    np.testing.assert_allclose(policies.visitation(model, policies.greedy_policy(reference.q), g),
                               (1 - g) * np.array([1, g, g * g, 0]), atol=1e-12)
    # "Wrong goal" (see the corridor test): per-state disagreement 0/3, 2/5, 5/5, weighted 1 : g : g^2
    r = row(assess(config))
    assert r.route_disagreement == pytest.approx((g * 2 / 5 + g * g) / (1 + g + g * g), abs=1e-12)
    # its greedy policy stays in state 1 (the bumps, -0.02, beat right, -1.01): never reaches G
    assert r.heuristic_policy_value == 0.0
    # a potential with Phi(G) = 0 leaves the optimum of r + F where it was (Ng et al.)
    assert r.shaped_policy_value == pytest.approx(1.0, abs=1e-9)
    # the right potential climbs to G: the greedy policy is optimal
    assert row(assess(parse_study(study_data(CORRIDOR, table([1, 2, 3, 4]))))).heuristic_policy_value == (
        pytest.approx(1.0, abs=1e-9))
    # A bonus for entering cell 1 (reward hacking a sub-goal): greedy, it bumps in place on cell 1; the
    # optimum of r + H shuttles 0 <-> 1 (a bonus every 2 steps, worth ~50, beats G's 1): both never finish.
    (tmp_path / "bonus.py").write_text("import jax.numpy as jnp\n\n\ndef reward(obs, action, next_obs):\n"
                                       "    return jnp.where(next_obs == 1, 1.0, 0.0)\n")
    bonus = {"name": "python", "file": "bonus.py", "function": "reward", "kind": "reward"}
    hack = row(assess(parse_study(study_data(CORRIDOR, bonus), str(tmp_path))))
    assert (hack.heuristic_policy_value, hack.shaped_policy_value) == (0.0, 0.0)
    # one step at a time: state 0 agrees 3 times; state 1 (right 0 < bumps 1, left 0): 2 against, 1 tie;
    # state 2 (right 0, bumps 0, left 1): 3 against (left), 2 ties: 5 of 13 against, 3 ties
    assert (hack.disagreement, hack.silent) == (pytest.approx(5 / 13, abs=1e-12), pytest.approx(3 / 13))

    # 3x3 lake with the hole-blind Manhattan potential (see the lake test). Optimal: 0 -> {down, right}
    # at random, then around the hole: d(0) = 1, d(1) = d(3) = g / 2, d(2) = d(6) = g^2 / 2, d(5) = d(7)
    # = g^3 / 2 (times 1 - g); only states 1 and 3 disagree, on 2 of their 6 pairs.
    lake = row(assess(parse_study(study_data(LAKE, table([0, 1, 2, 1, 2, 3, 2, 3, 4])))))
    assert lake.route_disagreement == pytest.approx((g / 3) / (1 + g + g * g + g ** 3), abs=1e-12)
    # greedy: 0 -> 1 or 3, where down/right tie between the hole and the way on: half the episodes
    # fall in; the rest reach G in 4 moves (g^3), as the optimal policy does. V(0) / V*(0) = 1/2.
    assert lake.heuristic_policy_value == pytest.approx(0.5, abs=1e-9)


def test_predictiveness_carries_the_seeds_spread_into_its_interval():
    import pandas as pd

    from heurl.assess.calibration import predictiveness

    frame = pd.DataFrame({"label": ["a", "b", "c", "d"], "disagreement": [0.1, 0.2, 0.3, 0.4],
                          "measured_success_Q": [1.0, 0.5, 0.5, 0.0]})
    fixed = predictiveness(frame).set_index("measure").loc["disagreement"]
    # each heuristic's two seeds: b and c succeed once each, so a resample can see b fail and c succeed
    seeds = {"Q": [np.array([1.0, 1.0]), np.array([1.0, 0.0]), np.array([1.0, 0.0]), np.array([0.0, 0.0])]}
    spread = predictiveness(frame, seeds).set_index("measure").loc["disagreement"]
    # ranks of x centred -1.5 -0.5 0.5 1.5, of y (tied b, c) 1.5 0 0 -1.5: rho = -4.5 / sqrt(5 * 4.5)
    assert spread.rho == fixed.rho == pytest.approx(-4.5 / np.sqrt(22.5), abs=1e-12)
    # with the seeds fixed no resample ranks a worse heuristic above a better one (rho <= -0.8);
    # resampled seeds can order b and c the other way round (y = 1, 0, 1, 0: rho = -0.45)
    assert fixed.rho_high < -0.8 < -0.45 <= spread.rho_high


def scipy_spearman(x, y):
    import scipy.stats

    return scipy.stats.spearmanr(x, y).statistic


def test_a_learned_reference_is_the_stored_runs_trained_critics(tmp_path, monkeypatch):
    """The learned reference must come from what LABEL's stored runs learned: the same corridor study
    with a learner that learns (alpha 0.5) and one that cannot (alpha 0: its table stays at 0), each
    read back as the reference (``from: LABEL``) and set against the exact V* of the corridor's model."""
    from heurl.assess.learned import LearnedValues, learned_assessment, stored_values
    from heurl.study.execution.run import run_study
    from heurl.study.storage.results import StudyResults

    data = study_data(CORRIDOR, table([0, 2, 1, 0]), baseline=True, episodes=200)
    learner = data["algorithms"][0]
    learner["hyperparameters"]["alpha"] = 0.5
    data["algorithms"].append({**learner, "label": "untrained",
                               "hyperparameters": {**learner["hyperparameters"], "alpha": 0.0}})
    data["corruption"]["error_rates"] = []  # the reference needs only the runs without heuristic
    plain = parse_study(data)
    run_study(plain, tmp_path, workers=1, progress=False)
    # read back through StoredRun's best policy and the algorithm's value: one value function per seed,
    # and the trained ones rank the cells nearer G higher, as V* does
    task = plain.tasks[0]
    v_star = optimal_reference(transition_model(task.env.build(), "corridor"), GAMMA).values[:3]
    critics = stored_values(StudyResults.load(tmp_path), "Q", task)
    assert len(critics.params) == len(plain.seeds)
    for params in critics.params:
        v = np.asarray(critics.value(params, jnp.arange(3, dtype=jnp.int32)), float)
        assert scipy_spearman(v, v_star) == 1.0

    def wrong_goal(reference, out=None):
        assessed = dict(data, assess={"reference": reference, "heuristics": [WRONG]})
        return row(assess(parse_study(assessed), out), "wrong goal")

    learned = {"name": "learned", "states": 96, "outcomes": 1}
    loads, load = [], StudyResults.load.__func__
    with monkeypatch.context() as m:  # the store is read once: references, placement and all
        counted = classmethod(lambda cls, *a, **k: loads.append(a) or load(cls, *a, **k))
        m.setattr(StudyResults, "load", counted)
        trained = wrong_goal({**learned, "from": "Q"}, tmp_path)
    assert len(loads) == 1
    untrained = wrong_goal({**learned, "from": "untrained"}, tmp_path)
    exact = wrong_goal({"name": "optimal"})  # V* by value iteration (the corridor test: 7/13, 2/3)
    # The untrained table is 0 everywhere (its greedy policy, ties broken at random, walks at random, so
    # every cell is drawn), so its Q(s, a) = r + g * 0 differs only where a move enters G:
    # state 2's right (1) against its three others (0). "Wrong goal" ranks all three of them above right
    # (left 0.98, stays -0.01, right -1), and its greedy action there (left) is not right: both 1.
    assert (untrained.disagreement, untrained.action_disagreement) == (1.0, 1.0)
    # The trained critics rank states 0 < 1 < 2 as V* does, so they count the pairs V* counts and order
    # them alike: the measures are V*'s up to how often each state was drawn (a third each, about).
    for measure in ("disagreement", "action_disagreement"):
        assert abs(trained[measure] - exact[measure]) < 0.1 < abs(untrained[measure] - exact[measure])
    assert trained.disagreement_low < exact.disagreement < trained.disagreement_high
    assert np.isnan(trained.heuristic_policy_value)  # a learned reference has no model to evaluate policies

    # The seeds' spread is carried into the interval: one trained seed against it and an untrained one
    config = parse_study(dict(data, assess={"reference": {**learned, "from": "Q"}, "heuristics": [WRONG]}))
    blank = stored_values(StudyResults.load(tmp_path), "untrained", task)
    width = {}
    for name, params in (("one", critics.params[:1]), ("split", (critics.params[0], blank.params[0]))):
        reference = LearnedValues(critics.value, critics.act, params)
        (r,) = learned_assessment(config, task, config.assess, reference)
        width[name] = r.high - r.low
    assert width["split"] > 2 * width["one"]


def test_how_well_the_measures_predict_is_at_the_studys_confidence(tmp_path, monkeypatch, capsys):
    """The CLI and the report give the rho intervals at the study's ``analysis.confidence``, not 95%."""
    import yaml

    from heurl.assess.assess import assessment
    from heurl.assess.calibration import prediction_quality
    from heurl.cli import main
    from heurl.report.assessment import assessment_section
    from heurl.study.storage.results import StudyResults
    from heurl.study.storage.store import RunResult

    potentials = {"right": [1, 2, 3, 4], "wrong goal": [0, 2, 1, 0], "reversed": [4, 3, 2, 1],
                  "zigzag": [0, 1, 0, 1]}
    data = study_data(CORRIDOR, table([1, 2, 3, 4]), assess={"heuristics": [
        {"label": label, "heuristic": table(values)} for label, values in potentials.items()]})
    data.update(seeds=4, analysis={"confidence": 0.6})
    study = parse_study(data)
    # each seed's one evaluation: succeeded (1) or not (0); the study's own e = 0 always succeeds
    succeeded = {"": [1, 1, 1, 1], "right": [1, 1, 1, 0], "wrong goal": [1, 0, 1, 0],
                 "reversed": [0, 1, 0, 0], "zigzag": [1, 1, 0, 0]}
    planned = plan_runs(study)
    outcome = lambda run: succeeded[run.condition.assessed][study.seeds.index(run.seed)]  # noqa: E731
    stored = {run.run_id: RunResult(run.run_id, {"budget_unit": "episodes"}, {
        "eval/success_rate": np.array([outcome(run)], float), "eval/x": np.array([20])}) for run in planned}
    results = StudyResults(study, planned, stored, directory=tmp_path)
    frame = assessment(study, results)
    at_study, at_95 = (prediction_quality(frame, results, c).set_index("measure").loc["disagreement"]
                       for c in (0.6, 0.95))
    assert at_95.rho_low < at_study.rho_low <= at_study.rho_high < at_95.rho_high  # 60% inside 95%

    module = __import__("sys").modules["heurl.assess.assess"]  # heurl.assess.assess is also the function
    monkeypatch.setattr(module, "stored_results", lambda out: results)  # the CLI reads the results above
    (tmp_path / "s.yaml").write_text(yaml.safe_dump(data))
    assert main(["heuristic", "assess", str(tmp_path / "s.yaml"), "--out", str(tmp_path)]) == 0
    printed = capsys.readouterr().out
    assert "60% bootstrap interval" in printed
    line = next(x.split() for x in printed.splitlines() if x.split()[:2] == ["Q", "disagreement"])
    assert line[2:5] == [f"{at_study.rho:.2f}", f"{at_study.rho_low:.2f}", f"{at_study.rho_high:.2f}"]

    report = "\n".join(assessment_section(results, tmp_path))
    assert (f"| Q | disagreement | {at_study.rho:.2f} | [{at_study.rho_low:.2f}, {at_study.rho_high:.2f}] |"
            in report)


def test_a_learned_reference_from_critics_of_a_normalized_reward_is_refused():
    """PPO's norm_reward divides the reward by a running return scale that the stored policy does not keep:
    its critic's V is in other units than the reward r of r + gamma V(s'), so it cannot be a reference."""
    from heurl.assess.assess import assessment
    from heurl.errors import ConfigError
    from heurl.study.storage.results import StudyResults
    from heurl.study.storage.store import RunResult

    def stored(norm_reward):
        data = study_data(CORRIDOR, table([0, 2, 1, 0]), baseline=True,
                          assess={"reference": {"name": "learned", "from": "PPO"}})
        data["algorithms"] = [{"name": "ppo", "label": "PPO", "hyperparameters": {
            "total_timesteps": 64, "num_envs": 1, "num_steps": 16, "num_minibatches": 1, "eval_every": 64,
            "norm_reward": norm_reward}}]
        study = parse_study(data)
        planned = plan_runs(study)
        # stored runs without their policies: the refusal must come before any policy is read
        return study, StudyResults(study, planned, {r.run_id: RunResult(r.run_id, {}, {}) for r in planned})

    normalized, plain = stored(True), stored(False)
    with pytest.raises(ConfigError) as refusal:
        assessment(*normalized)
    assert refusal.value.field == "assess.reference.from" and "norm_reward: false" in str(refusal.value)
    with pytest.raises(ConfigError) as missing:  # without norm_reward it goes on, to read the policies
        assessment(*plain)
    assert "norm_reward" not in str(missing.value)
