"""examples/own_task, a user's project (own env, an LLM-style heuristic file, own algorithm), trained end
to end through the CLI as docs/extending.md tells; and the algorithm contract's refusals."""

import os
import re
import subprocess
import sys
from pathlib import Path

import pytest

import heurl.algos as algos
from heurl.algos.registry import Algorithm, algorithm
from heurl.cli import main
from heurl.errors import ConfigError
from heurl.study.file.config import parse_study

ROOT = Path(__file__).parents[1]
EXAMPLE = ROOT / "examples" / "own_task"


def heurl(*args, cwd=None):
    return subprocess.run([sys.executable, "-m", "heurl.cli", *args], capture_output=True, text=True,
                          env=os.environ, cwd=cwd)


def test_the_guide_shows_the_example_files_as_they_are():
    guide = (ROOT / "docs" / "extending.md").read_text()
    blocks = re.findall(r"```(?:python|yaml)\n(.*?)```", guide, re.S)
    for name in ("expected_sarsa.py", "corridor.py", "llm_heuristic.py", "study.yaml"):
        assert (EXAMPLE / name).read_text() in blocks, f"docs/extending.md has an old copy of {name}"


def test_the_guide_walks_the_taxi_example_as_it_is():
    guide = (ROOT / "docs" / "extending.md").read_text()
    blocks = re.findall(r"```(?:python|yaml)\n(.*?)```", guide, re.S)
    for name in ("taxi_heuristic.py", "study.yaml"):
        assert (ROOT / "examples" / "taxi" / name).read_text() in blocks, f"docs/extending.md: old {name}"


def test_the_taxi_example_goes_from_study_file_to_report_from_anywhere(tmp_path, monkeypatch, capsys):
    study = ROOT / "examples" / "taxi" / "study.yaml"
    out = tmp_path / "results"
    # check and status from elsewhere in this process; the run and the report, which find the study's code
    # from the stored folder, in fresh ones
    monkeypatch.chdir(tmp_path)
    assert main(["study", "check", str(study), "--no-estimate"]) == 0
    assert capsys.readouterr().out.startswith("taxi: 12 runs in 1 compiled chunks")
    run = heurl("study", "run", str(study), "--out", str(out), "--no-progress", "--scale", "0.01",
                cwd=tmp_path)
    assert run.returncode == 0, run.stderr
    assert main(["study", "status", str(out)]) == 0
    assert re.search(r"Taxi-v4\s+Q-learning\s+12\s", capsys.readouterr().out)  # 12 runs stored
    done = heurl("study", "report", str(out), cwd=tmp_path)
    assert done.returncode == 0, done.stderr
    text = (out / "report.md").read_text()
    assert text.startswith("# taxi\n\nHow far does Q-learning tolerate a wall-blind distance potential")
    assert "heuristic: `python` (" in text and "scale 0.5" in text
    assert "heuristic route" not in text and "paper: unstable" not in text
    assert "![Q-learning across conditions](figures/by_algorithm_success_rate_Q-learning.png)" in text


def test_the_example_trains_and_reports_through_the_cli(tmp_path):
    out = tmp_path / "results"
    run = heurl("study", "run", str(EXAMPLE / "study.yaml"), "--out", str(out), "--no-progress", cwd=tmp_path)
    assert run.returncode == 0, run.stderr
    assert run.stdout.startswith("18 runs trained, 0 already stored")
    report = heurl("study", "report", str(out), cwd=tmp_path)  # elsewhere: the stored folder finds the code
    assert report.returncode == 0, report.stderr
    text = (out / "report.md").read_text()
    assert "Runs stored: 18 of 18." in text
    rows = [line.split("|")[1:-1] for line in text.splitlines() if line.startswith("| Expected SARSA |")]
    # one row per condition each; the python heuristic has no route, so no route columns
    tolerance, routes = ([r for r in rows if len(r) == n] for n in (9, 5))
    assert "heuristic route" not in text
    assert [r[1].strip() for r in tolerance] == [r[1].strip() for r in routes] == ["no heuristic", "e=0", "e=0.5"]
    assert float(routes[1][3]) > 0.5  # Expected SARSA learns the corridor with the error-free heuristic
    again = heurl("study", "run", str(EXAMPLE / "study.yaml"), "--out", str(out), "--no-progress")
    assert again.stdout.startswith("0 runs trained, 18 already stored")
    check_a_user_policy_replays_and_renders(out, tmp_path)


def check_a_user_policy_replays_and_renders(out, tmp_path):
    """The user's algorithm's stored policy, through the CLI from elsewhere: its own evaluation played again
    gives the stored numbers, and an episode renders; ``value`` is the table-row maximum."""
    import jax.numpy as jnp
    import numpy as np

    from heurl import Results

    results = Results(out)
    run_id = next(run_id for run_id, result in results.runs.items()
                  if result.record["algorithm"] == "expected_sarsa:EXPECTED_SARSA")
    elsewhere = tmp_path / "elsewhere"
    elsewhere.mkdir()
    evaluation = heurl("policy", "evaluate", str(out), run_id[:10], "--policy", "best", cwd=elsewhere)
    assert evaluation.returncode == 0, evaluation.stderr
    rows = [line.split() for line in evaluation.stdout.splitlines()[1:]]
    assert len(rows) == 7 and all(row[1] == row[3] for row in rows), evaluation.stdout  # replayed == stored
    render = heurl("policy", "render", str(out), run_id[:10], "--out", "episode.png", cwd=elsewhere)
    assert render.returncode == 0, render.stderr
    assert (elsewhere / "episode.png").stat().st_size > 0
    stored = results.policy(run_id)
    policy = stored.policy_of("best")
    cells = jnp.arange(stored.build()[0].observation_space.n)
    np.testing.assert_array_equal(stored.algorithm.value(policy, cells),
                                  np.asarray(policy.params["q"]).max(-1))


def test_a_user_algorithm_that_breaks_the_contract_is_refused(tmp_path):
    (tmp_path / "my_algos.py").write_text('''
from heurl.algos.registry import Algorithm
from heurl.hyperparameters import hyperparameters, param

@hyperparameters
class NoEval:
    episodes: int = param(10)

class Plain:
    episodes: int = 10

def train(config, env, heuristic, params, key):
    return {}

NOT_AN_ALGORITHM = train
NO_EVAL = Algorithm("no_eval", NoEval, train, "episodes")
PLAIN = Algorithm("plain", Plain, train, "episodes")
WRONG_UNIT = Algorithm("wrong_unit", NoEval, train, "epochs")
''')

    def study(name):
        return parse_study(dict(name="t", env={"name": "FrozenLake"}, algorithms=[{"name": name}]),
                           str(tmp_path))

    with pytest.raises(ConfigError,
                       match=r"algorithms\[0\].name: my_algos:NOT_AN_ALGORITHM is a function, not a"):
        study("my_algos:NOT_AN_ALGORITHM")
    with pytest.raises(ConfigError, match=r"algorithms\[0\].name: no_eval's config_class has no eval_every"):
        study("my_algos:NO_EVAL")
    with pytest.raises(ConfigError, match=r"plain's config_class is not a @hyperparameters dataclass"):
        study("my_algos:PLAIN")
    with pytest.raises(ConfigError, match=r"algorithms\[0\].name: 'my_algos' has no 'MISSING'"):
        study("my_algos:MISSING")
    with pytest.raises(ConfigError, match=r"unknown algorithm 'qlearnin' \(did you mean 'qlearning'"):
        study("qlearnin")


def test_register_an_algorithm_by_name():
    sys.path.insert(0, str(EXAMPLE))
    try:
        from expected_sarsa import EXPECTED_SARSA
    finally:
        sys.path.remove(str(EXAMPLE))
    algos.register(EXPECTED_SARSA)
    assert algorithm("expected_sarsa") is EXPECTED_SARSA
    with pytest.raises(ValueError, match="already registered"):
        algos.register(Algorithm("qlearning", EXPECTED_SARSA.config_class, EXPECTED_SARSA.train, "episodes"))
    config = parse_study(dict(name="t", env={"name": "FrozenLake"}, seeds=1,
                              algorithms=[{"name": "expected_sarsa", "sweep": {"alpha": [0.1, 0.5]}}]))
    assert [e.config.alpha for e in config.algorithms] == [0.1]
    assert config.algorithms[0].sweep == {"alpha": [0.1, 0.5]}
