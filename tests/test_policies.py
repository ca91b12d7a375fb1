"""Stored policies: every algorithm's final and best parameters are stored beside its records, checked on
read, evaluated again to the stored evaluation, and rendered; execution.keep_policies chooses what stays."""

import dataclasses
import hashlib
import shutil

import imageio.v3 as iio
import numpy as np
import pytest

from heurl.cli import main
from heurl.errors import ConfigError
from heurl.policy import rendering
from heurl.policy.evaluation import METRICS, evaluate_policy
from heurl.policy.rendering import render_policy
from heurl.policy.stored import StoredRun
from heurl.study.execution.run import run_study
from heurl.study.file.config import parse_study
from heurl.study.storage.results import StudyResults

FROZEN_LAKE = dict(name="FrozenLake", map="FL-A", max_episode_steps=30)
POINT_MAZE = dict(name="PointMaze", map="PM-A", max_episode_steps=25)
PPO_LIKE = dict(total_timesteps=256, num_envs=2, num_steps=32, num_minibatches=2, update_epochs=1,
                eval_every=128, eval_episodes=2, test_episodes=1)
SAC_LIKE = dict(total_timesteps=100, learning_starts=40, eval_every=50, buffer_size=100, batch_size=8,
                eval_episodes=2, test_episodes=1)
ALGORITHMS = {
    "frozen_lake": [
        dict(name="qlearning", hyperparameters=dict(episodes=40, eval_every=20, eval_episodes=3)),
        dict(name="dqn", hyperparameters=dict(episodes=6, eval_every=3, eval_episodes=2, learning_starts=20,
                                              buffer_size=200, batch_size=8, target_network_frequency=20)),
        dict(name="ppo", hyperparameters=PPO_LIKE),
        dict(name="hepo", hyperparameters=PPO_LIKE)],
    "point_maze": [dict(name="sac", hyperparameters=SAC_LIKE),
                   dict(name="hepo_sac", hyperparameters=SAC_LIKE)],
}


def study(env, algorithms, keep="both", **changes):
    heuristic = {"name": "path_potential"} if env["name"] == "FrozenLake" else {"name": "region"}
    return parse_study(dict(dict(
        name="policies", env=env, heuristic=heuristic, algorithms=algorithms, seeds=1,
        corruption=dict(error_rates=[0.2], no_heuristic_baseline=False),
        execution=dict(workers=1, keep_policies=keep)), **changes))


@pytest.fixture(scope="module", params=["frozen_lake", "point_maze"])
def stored_study(request, tmp_path_factory):
    out = tmp_path_factory.mktemp(request.param)
    run_study(study(FROZEN_LAKE if request.param == "frozen_lake" else POINT_MAZE, ALGORITHMS[request.param]),
              out, progress=False)
    return out


def runs_by_algorithm(out):
    results = StudyResults.load(out)
    return {spec.algorithm: results.stored[spec.run_id] for spec in results.planned}


def test_every_run_names_its_policy_file_whose_bytes_match_their_checksum(stored_study):
    runs = runs_by_algorithm(stored_study)
    assert len(runs) == len(ALGORITHMS["frozen_lake" if "qlearning" in runs else "point_maze"])
    for result in runs.values():
        entry = result.record["policy"]
        data = (stored_study / entry["file"]).read_bytes()
        assert entry["kept"] == "both" and entry["bytes"] == len(data)
        assert hashlib.sha256(data).hexdigest() == entry["sha256"]
        assert entry["file"] == f"policies/{entry['sha256']}.msgpack"
        assert not any(name.startswith("policy/") for name in result.arrays)  # the policy is not a record


def test_replaying_a_stored_policy_gives_its_stored_evaluation(stored_study):
    for algorithm, result in runs_by_algorithm(stored_study).items():
        run = StoredRun.load(stored_study, result.run_id)
        for which in ("final", "best"):
            evaluation = evaluate_policy(run, which)
            assert evaluation.stored is not None, (algorithm, which)
            for name in METRICS:  # same episodes; returns to float32 rounding (Point Maze's fused physics)
                np.testing.assert_allclose(evaluation.metrics[name], evaluation.stored[name], rtol=1e-5, atol=1e-5,
                                           err_msg=f"{algorithm} {which} {name}")
            assert evaluation.metrics["length"] == evaluation.stored["length"]
        assert run.x("final") == result.arrays["eval/x"][-1]
        assert run.x("best") in result.arrays["eval/x"]


def test_one_compiled_evaluation_serves_every_policy_of_its_shape_with_the_bits_of_its_own(stored_study,
                                                                                           monkeypatch):
    """Evaluations compile once per program shape (``heurl.policy.programs``); a shared program reads the
    policy, its float hyperparameters and its heuristic's parameters as arguments, so another run's policy
    gets the bits a program compiled for it alone gives; what shapes the program keys it apart."""
    import jax

    from heurl.policy import programs
    from heurl.policy.evaluation import episode_totals

    result = next(iter(runs_by_algorithm(stored_study).values()))
    run = StoredRun.load(stored_study, result.run_id)
    # another run of the same shape: another discount of the heuristic term, so other terms
    other = dataclasses.replace(run, spec=dataclasses.replace(run.spec, heuristic_params=dataclasses.replace(
        run.spec.heuristic_params, gamma_shape=0.5)))
    key, episodes = run.evaluation_key("final"), run.spec.config.eval_episodes  # the replays' program
    episode_totals(run, "final", key, episodes)
    compiled = len(programs._programs)
    shared = {which: jax.device_get(episode_totals(other, which, key, episodes))
              for which in ("final", "best")}
    assert len(programs._programs) == compiled  # both policies of the other run: the same program
    monkeypatch.setattr(programs, "_programs", {})
    for which, totals in shared.items():  # compiled for the other run alone
        own = jax.device_get(episode_totals(other, which, key, episodes))
        for name in totals:
            np.testing.assert_array_equal(totals[name], own[name], err_msg=f"{which} {name}")
    assert not np.array_equal(shared["final"]["true_heuristic"],
                              jax.device_get(episode_totals(run, "final", key, episodes))["true_heuristic"])
    args = (run.spec.config, run.policy_of("final").params, run.spec.heuristic_params, key)
    what = ("evaluate", episodes, True)
    keys = {programs.program_key(run, what, args),
            programs.program_key(dataclasses.replace(run, spec=dataclasses.replace(  # a static hyperparameter
                run.spec, config=dataclasses.replace(run.spec.config, eval_every=1))), what, args),
            programs.program_key(run, ("evaluate", episodes + 1, True), args),
            programs.program_key(run, what, (*args[:3], jax.random.split(key, 2)))}
    assert len(keys) == 4


def test_code_named_by_an_import_path_keys_its_programs_by_its_folder():
    """The folder is no part of a task's repr; where an import path names code, the same name in another
    folder is other code, so its programs (trained and played) are kept apart; heurl's own are shared."""
    from heurl.heuristics.registry import NoHeuristic
    from heurl.study.file.config import EnvSpec, code_folder

    own, theirs = EnvSpec("FrozenLake", folder="/a"), EnvSpec("my_envs:make", folder="/a")
    assert repr(theirs) == repr(dataclasses.replace(theirs, folder="/b"))
    assert code_folder("my_envs_algo:ALGO", own, NoHeuristic()) == "/a"
    assert code_folder("qlearning", theirs, NoHeuristic()) == "/a"
    assert code_folder("qlearning", dataclasses.replace(theirs, folder="/b"), NoHeuristic()) == "/b"
    assert code_folder("qlearning", own, NoHeuristic()) is None
    assert code_folder("qlearning", dataclasses.replace(own, folder="/b"), NoHeuristic()) is None


def test_a_seed_draws_fresh_episodes_and_episodes_sets_their_number(stored_study):
    result = next(iter(runs_by_algorithm(stored_study).values()))
    run = StoredRun.load(stored_study, result.run_id[:8])
    fresh = evaluate_policy(run, "final", episodes=7, seed=123)
    assert fresh.episodes == 7 and fresh.seed == 123
    # a success rate over 7 episodes is a multiple of 1/7; the stored one, over 2 or 3, generally is not
    assert abs(fresh.metrics["success_rate"] * 7 - round(fresh.metrics["success_rate"] * 7)) < 1e-5


def test_more_episodes_than_free_memory_holds_are_refused_before_any_is_played(stored_study, monkeypatch):
    """Every algorithm's evaluation program says what it needs once compiled: 10^8 episodes need more
    than the 1 GiB this test leaves free, and the refusal says how many would fit."""
    from heurl.policy import evaluation

    monkeypatch.setattr(evaluation, "free_memory", lambda device: 2**30)
    for algorithm, result in runs_by_algorithm(stored_study).items():
        run = StoredRun.load(stored_study, result.run_id)
        with pytest.raises(ConfigError, match=r"^--episodes: 100,000,000 episodes need [\d,.]+ GiB at once, "
                                              r"and this machine has 1.0 GiB free \(play at most [\d,]+\)"):
            evaluate_policy(run, "final", episodes=100_000_000, seed=1)
        few = run.spec.config.eval_episodes  # a few fit (the program of the replayed evaluations)
        assert evaluate_policy(run, "final", episodes=few, seed=1).episodes == few, algorithm


def test_render_writes_an_animation_of_one_episode(stored_study, tmp_path):
    runs = runs_by_algorithm(stored_study)
    algorithm = "qlearning" if "qlearning" in runs else "sac"
    path = render_policy(stored_study, runs[algorithm].run_id, tmp_path / "episode.gif")
    frames = iio.imread(path, index=None)
    positions, _ = rendering.rendered_episode(StoredRun.load(stored_study, runs[algorithm].run_id))
    # a frame per step, start included (Pillow merges repeated frames, as where the agent stands still)
    assert frames.ndim == 4 and 2 <= len(frames) <= min(len(positions), rendering.MAX_FRAMES)
    assert len({frame.tobytes() for frame in frames}) > 1  # the agent moves from frame to frame
    still = render_policy(stored_study, runs[algorithm].run_id, tmp_path / "last.png")
    assert iio.imread(still).shape[-1] in (3, 4)


def test_render_writes_an_mp4_that_reads_back_frame_for_frame(stored_study, tmp_path):
    pytest.importorskip("imageio_ffmpeg")
    runs = runs_by_algorithm(stored_study)
    algorithm = "qlearning" if "qlearning" in runs else "sac"
    run = StoredRun.load(stored_study, runs[algorithm].run_id)
    path = render_policy(stored_study, run.result.run_id, tmp_path / "episode.mp4")
    frames = list(iio.imiter(path, plugin="FFMPEG"))
    positions, _ = rendering.rendered_episode(run)
    assert path.suffix == ".mp4" and not list(tmp_path.glob(".tmp-*"))
    assert 2 <= len(frames) <= min(len(positions), rendering.MAX_FRAMES)
    assert len({np.asarray(frame).tobytes() for frame in frames}) > 1


def test_an_environment_without_a_picture_gets_its_episode_drawn_in_the_format_asked(stored_study, tmp_path,
                                                                                     monkeypatch):
    monkeypatch.setattr(rendering, "picture_position", lambda env: None)
    run = StoredRun.load(stored_study, next(iter(runs_by_algorithm(stored_study).values())).run_id)
    path = render_policy(stored_study, run.spec.run_id, tmp_path / "episode.gif")
    assert path == tmp_path / "episode.gif"  # never another name
    frames = iio.imread(path, index=None)
    assert frames.ndim == 4 and len({frame.tobytes() for frame in frames}) > 1  # the timeline grows
    episode = rendering.recorded_episode(run)
    _, totals = rendering.rendered_episode(run)  # the same episode as the map's
    assert len(episode.rewards) == int(totals["length"]) + 1
    assert float(episode.rewards.sum()) == pytest.approx(float(totals["task_return"]))


def test_the_cli_evaluates_and_renders_and_reports_bad_input(stored_study, tmp_path, capsys):
    run_id = next(iter(runs_by_algorithm(stored_study).values())).run_id
    assert main(["policy", "evaluate", str(stored_study), run_id[:6], "--policy", "best"]) == 0
    assert "success_rate" in capsys.readouterr().out
    assert main(["policy", "render", str(stored_study), "no-such-run", "--out", str(tmp_path / "x.gif")]) == 2
    assert "RUN" in capsys.readouterr().err
    assert main(["policy", "render", str(stored_study), run_id, "--out", str(tmp_path / "x.avi")]) == 2
    assert "--out" in capsys.readouterr().err


QLEARNING = [ALGORITHMS["frozen_lake"][0]]


@pytest.mark.parametrize("keep, kept", [("best", {"best", "eval_key"}), ("none", None)])
def test_keep_policies_keeps_the_best_only_or_nothing(tmp_path, keep, kept):
    run_study(study(FROZEN_LAKE, QLEARNING, keep), tmp_path, progress=False)
    (result,) = StudyResults.load(tmp_path).stored.values()
    if kept is None:
        assert result.record["policy"]["file"] is None and not (tmp_path / "policies").exists()
        with pytest.raises(ConfigError, match="no stored policy"):
            StoredRun.load(tmp_path, result.run_id)
        return
    run = StoredRun.load(tmp_path, result.run_id)
    assert set(run.policy) == kept
    with pytest.raises(ConfigError, match="no final policy"):
        evaluate_policy(run, "final")


@pytest.fixture(scope="module")
def qlearning_study(tmp_path_factory):
    """A Q-learning study of two seeds that keeps both policies, trained once for the tests that read
    or change a copy of it."""
    out = tmp_path_factory.mktemp("qlearning")
    run_study(study(FROZEN_LAKE, QLEARNING, seeds=2), out, progress=False)
    return out


def copy_of(stored, tmp_path):
    shutil.copytree(stored, tmp_path / "study")
    return tmp_path / "study"


def test_a_damaged_policy_file_is_refused(qlearning_study, tmp_path):
    out = copy_of(qlearning_study, tmp_path)
    result = next(iter(StudyResults.load(out).stored.values()))
    path = out / result.record["policy"]["file"]
    data = bytearray(path.read_bytes())
    data[len(data) // 2] ^= 0xFF
    path.write_bytes(bytes(data))
    with pytest.raises(ConfigError, match="checksum"):
        StoredRun.load(out, result.run_id)


def test_the_policy_is_written_before_the_records_that_name_it(tmp_path, monkeypatch):
    from heurl.study.storage import store

    def crash(self, chunk_id, results):
        for r in results:  # by now every policy the records will name is on disk
            assert (tmp_path / r.record["policy"]["file"]).exists()
        raise KeyboardInterrupt

    monkeypatch.setattr(store.ResultStore, "write_chunk", crash)
    with pytest.raises(KeyboardInterrupt):
        run_study(study(FROZEN_LAKE, QLEARNING), tmp_path, progress=False)
    assert not StudyResults.load(tmp_path).stored
    assert len(list((tmp_path / "policies").glob("*.msgpack"))) == 1


def test_the_report_links_each_curve_to_its_runs_and_the_render_command(qlearning_study, tmp_path):
    from heurl.report.markdown import write_report

    out = copy_of(qlearning_study, tmp_path)
    report = write_report(out).read_text()
    section = report[report.index("Stored policies"):]
    assert f"heurl policy render {out} RUN --out RUN.gif" in section
    planned = StudyResults.load(out).planned
    assert len(planned) == 2
    for spec in planned:
        assert f"| qlearning | {spec.condition.label} |" in section
        assert f"{spec.seed}: `{spec.run_id}`" in section


# --- value: what a stored policy's learner thinks a state is worth -------------------------------------

def dense(layer, x):
    return x @ np.asarray(layer["kernel"]) + np.asarray(layer["bias"])


def mlp(layers, x, activation):
    """Dense_0, Dense_1 with ``activation``, then the linear Dense_2: the networks of PPO and SAC."""
    hidden = activation(dense(layers["Dense_1"], activation(dense(layers["Dense_0"], x))))
    return dense(layers["Dense_2"], hidden)


def relu(x):
    return np.maximum(x, 0.0)


def reference_value(algorithm: str, policy, obs) -> np.ndarray:
    """Each learner's V(s) written out in numpy from the stored parameters, independently of its modules."""
    params, obs = policy.params, np.asarray(obs)
    if algorithm == "qlearning":
        return np.asarray(params["q_table"])[obs].max(-1)
    if algorithm == "dqn":  # the one-hot first layer is a kernel row
        layers = params["params"]
        hidden = relu(np.asarray(layers["hidden_0"]["kernel"])[obs] + np.asarray(layers["hidden_0"]["bias"]))
        return dense(layers["q_values"], relu(dense(layers["hidden_1"], hidden))).max(-1)
    if algorithm in ("ppo", "hepo"):
        stats = params["obs_stats"]
        x = np.eye(policy.env.observation_space.n, dtype=np.float32)[obs]
        x = np.clip((x - np.asarray(stats["mean"])) / np.sqrt(np.asarray(stats["var"]) + 1e-8), -10.0, 10.0)
        return mlp(params["agent"]["params"]["critic"], x, np.tanh)[..., 0]  # HEPO: the task stream's head
    # SAC and HEPO-SAC: the smaller twin at the actor's mean action (HEPO-SAC: the task stream)
    actor = params["actor"]["params"]
    trunk = relu(dense(actor["Dense_1"], relu(dense(actor["Dense_0"], obs))))
    low, high = policy.env.action_space.low, policy.env.action_space.high
    action = np.tanh(dense(actor["Dense_2"], trunk)) * (high - low) / 2.0 + (high + low) / 2.0
    twins = [{name: {k: np.asarray(v)[i] for k, v in layer.items()}
              for name, layer in params["q"]["params"].items()} for i in range(2)]
    q = np.stack([mlp(twin, np.concatenate([obs, action], -1), relu) for twin in twins]).min(0)
    return q[..., 0]


def test_value_is_each_learners_own_estimate_of_a_state(stored_study):
    import jax

    for algorithm, result in runs_by_algorithm(stored_study).items():
        run = StoredRun.load(stored_study, result.run_id)
        policy = run.policy_of("best")
        env = policy.env
        if algorithm in ("qlearning", "dqn", "ppo", "hepo"):
            obs = np.arange(env.observation_space.n)
        else:
            obs = np.asarray(jax.vmap(env.reset)(jax.random.split(jax.random.key(0), 5))[0])
        values = np.asarray(run.algorithm.value(policy, obs))
        assert values.shape == (len(obs),), algorithm
        np.testing.assert_allclose(values, reference_value(algorithm, policy, obs), rtol=1e-4, atol=1e-5,
                                   err_msg=algorithm)
        one = run.algorithm.value(policy, obs[0])  # one observation as well as a batch
        np.testing.assert_allclose(one, values[0], rtol=1e-5, atol=1e-6, err_msg=algorithm)
