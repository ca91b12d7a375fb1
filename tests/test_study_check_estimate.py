"""`heurl study check` shows each chunk's labels, task, conditions, seeds and budget, and estimates the
study's time from stored wall times or a short probe."""

import numpy as np
import pytest
import yaml

from heurl import cli
from heurl.study.execution import estimate
from heurl.study.file.config import parse_study
from heurl.study.planning.plan import plan_chunks, plan_runs
from heurl.study.storage.store import ResultStore, RunResult

LAKE = dict(env=dict(name="FrozenLake", desc=["SFFF", "FHFH", "FFFG"]),
            heuristic=dict(name="path_potential", path=[[0, 0], [1, 0], [2, 0], [2, 1], [2, 2], [2, 3]]))
STUDY = dict(name="two", **LAKE,
             corruption=dict(error_rates=[0.0, 0.1, 0.2, 0.3], no_heuristic_baseline=True),
             seeds=[3, 4], evaluation=dict(every=100, episodes=2),
             algorithms=[dict(name="qlearning", label="Q fast", hyperparameters=dict(episodes=2000)),
                         dict(name="dqn", label="Deep", hyperparameters=dict(episodes=300))])


def study_file(tmp_path, study=STUDY):
    path = tmp_path / "study.yaml"
    path.write_text(yaml.safe_dump(study))
    return path


def test_check_shows_each_chunks_labels_task_conditions_seeds_and_budget(tmp_path, capsys):
    assert cli.main(["study", "check", str(study_file(tmp_path)), "--no-estimate"]) == 0
    out = capsys.readouterr().out
    lines = out.splitlines()
    assert lines[0] == "two: 20 runs in 2 compiled chunks"
    q, d = lines[1], lines[2]
    assert q.startswith("  1. Q fast on FrozenLake (qlearning): 10 runs;")
    assert d.startswith("  2. Deep on FrozenLake (dqn)")
    assert "no heuristic, e=0..0.3 (5 conditions)" in q and "seeds 3-4" in q
    assert "2,000 episodes per run, 20,000 in all" in q and "300 episodes per run, 3,000 in all" in d
    assert "estimate" not in out


def test_a_few_conditions_are_named_and_padding_shows_the_batch(tmp_path, capsys):
    study = dict(STUDY, corruption=dict(error_rates=[0.0, 0.5], no_heuristic_baseline=False), seeds=5,
                 execution=dict(chunk_runs=4), algorithms=STUDY["algorithms"][:1])
    assert cli.main(["study", "check", str(study_file(tmp_path, study)), "--no-estimate"]) == 0
    lines = capsys.readouterr().out.splitlines()
    assert lines[0] == "two: 10 runs in 3 compiled chunks"  # 10 runs at most 4 a chunk: 4, 4, 2 padded to 4
    assert "e=0" in lines[1] and "seeds 0-3" in lines[1]
    assert "2 runs, batch 4" in lines[3] and "e=0.5" in lines[3]


def planned(study):
    config = parse_study(study)
    return plan_chunks(config, plan_runs(config))


def test_the_estimate_from_stored_wall_times_counts_compiles_once_per_worker(tmp_path, capsys):
    study = dict(STUDY, execution=dict(chunk_runs=5), algorithms=STUDY["algorithms"][:1])
    first, second = planned(study)  # one program shape, two chunks of 5 runs
    store = ResultStore(tmp_path / "out")
    with store.lock():
        store.write_chunk(first.chunk_id, [
            RunResult(r.run_id, dict(chunk=dict(compile_s=10.0, train_s=30.0, batch=5)),
                      {"eval/x": np.arange(2)}) for r in first.runs])
    one = estimate.estimate_study([first, second], 1, store.root, probe=False)
    assert (one.total_s, one.left_s, one.stored_runs) == (pytest.approx(70.0), pytest.approx(40.0), 5)
    assert {t.source for t in one.chunks.values()} == {"stored"}
    two = estimate.estimate_study([first, second], 2, store.root, probe=False)
    assert two.total_s == pytest.approx(40.0)  # each worker compiles its own program
    path = study_file(tmp_path, study)
    assert cli.main(["study", "check", str(path), "--out", str(store.root), "--workers", "1"]) == 0
    assert ("estimate on this machine: about 70 s with 1 worker, 40 s of it still to train "
            "(from stored wall times of 5 runs)") in capsys.readouterr().out


def test_the_probe_trains_one_program_group_on_a_percent_of_the_budget_and_scales_its_work_back(monkeypatch):
    study = dict(STUDY, execution=dict(vmap_runs=4))
    chunks = planned(study)  # qlearning: 10 runs 4 side by side (3 groups); dqn: 10 runs, 4 side by side
    probes = []

    def timed(chunk, process):
        probes.append(chunk)
        arrays = {"train/length": np.full(chunk.runs[0].config.episodes, 40)}
        if chunk.algorithm == "dqn":  # its loop runs by steps: its time follows its episodes' lengths
            arrays["train/steps"] = np.array([40 * chunk.runs[0].config.episodes])
        # its process took 4 s to start, then compiled and trained
        return RunResult("x", dict(chunk=dict(compile_s=2.0, train_s=0.5, batch=chunk.batch)), arrays), 6.5

    monkeypatch.setattr(estimate, "trained_apart", timed)
    result = estimate.estimate_study(chunks, 1, probe=True)
    assert len(probes) == 2
    for probe, chunk in zip(probes, chunks):
        assert len(probe.runs) == probe.batch == 4
        assert probe.runs[0].config.episodes == round(chunk.runs[0].config.episodes * 0.01)
        assert probe.runs[0].config.eval_every == probe.runs[0].config.episodes  # evaluated once, at the end
    # the work of a run is its episodes plus its evaluations' (2 episodes every 100), the probe's likewise:
    # Q: 2,000 + 20 x 2 episodes against the probe's 20 + 1 x 2; DQN: 300 + 3 x 2 against 3 + 1 x 2
    q, dqn = (result.chunks[chunk.chunk_id] for chunk in chunks)
    assert (q.compile_s, q.train_s, q.source) == (2.0, pytest.approx(0.5 * 3 * 2040 / 22), "probe")
    assert (dqn.compile_s, dqn.train_s, dqn.source) == (2.0, pytest.approx(0.5 * 3 * 306 / 5), "probe")
    assert result.total_s == pytest.approx(4.0 + 2 * 2.0 + q.train_s + dqn.train_s)  # one process: no workers
    assert estimate.estimate_study(chunks, 2, probe=True).start_s == 8.0  # ``study run``'s and its workers'
    assert "of which 4 s is starting processes" in result.describe()
    text = result.describe()
    assert "timed probe" in text and "Q fast 1%" in text
    assert result.probes["Q fast"].upper_bound is False and result.probes["Deep"].upper_bound is True
    assert text.startswith("estimate on this machine: at most")  # DQN's part is an upper bound...
    assert "Deep: its time follows its episodes' steps" in text
    assert "played 40 steps per training episode" in text
    assert "Q fast:" not in text  # ...Q-learning's fixed-length episodes cost what they cost
    assert "the probes took" in text  # its own cost


def test_a_budget_too_small_to_scale_takes_a_larger_probe_fraction(monkeypatch):
    study = dict(STUDY, evaluation=dict(every=150, episodes=2),
                 algorithms=[dict(name="qlearning", label="Q", hyperparameters=dict(episodes=300))])
    [chunk] = planned(study)  # 1% and 3%: 3 episodes every 2, 9 every 4 are no budget; 10%: 30 every 15
    timed = dict(compile_s=0.0, train_s=1.0)
    monkeypatch.setattr(estimate, "trained_apart",
                        lambda c, process: (RunResult("x", dict(chunk=dict(timed, batch=c.batch)), {}), 1.0))
    result = estimate.estimate_study([chunk], 1)
    fraction = result.probe_fraction["Q"]
    assert fraction == 0.1
    scaled = estimate.probe_config(chunk.runs[0].config, fraction)
    assert scaled.episodes == scaled.eval_every == 30
    assert result.chunks[chunk.chunk_id].train_s == pytest.approx((300 + 2 * 2) / (30 + 2))


def test_with_nothing_stored_and_no_probe_there_is_no_estimate_rather_than_zero():
    result = estimate.estimate_study(planned(STUDY), 1, probe=False)
    assert result.describe() == "no estimate on this machine: no chunk has a stored run or could be probed"


def test_the_work_of_a_budget_in_steps_counts_evaluation_steps_at_most_one_evaluation_per_iteration():
    from heurl.algos.ppo import PPOConfig

    # one rollout of 4 x 512 steps: PPO evaluates once, though 2,048 steps hold 102 multiples of 20
    one_iteration = PPOConfig(total_timesteps=2048, eval_every=20, num_envs=4, num_steps=512, eval_episodes=3)
    assert estimate.work(one_iteration, {"eval/length": np.array([100.0, 300.0])}) == 2048 + 1 * 3 * 200
    eight = PPOConfig(total_timesteps=2048, eval_every=512, num_envs=4, num_steps=64, eval_episodes=3)
    assert estimate.work(eight, {"eval/length": np.array([200.0])}) == 2048 + 4 * 3 * 200
    assert estimate.probe_config(one_iteration, 1.0) is one_iteration  # in full: as the run trains it


def test_a_probe_trains_at_most_probe_units_in_all_and_scales_back_by_the_runs_it_left_out(monkeypatch):
    # wide groups of long budgets: 10 SAC runs side by side at 60,000 steps (1%: 600 each), and 10 PPO
    # runs of 1,024-step iterations at 65,536 (1%: no iteration; 3%: 1,966 steps, one iteration of 1,024)
    maze = dict(name="PointMaze", map="PM-A", max_episode_steps=50)
    study = dict(name="wide", env=maze, heuristic=dict(name="region"), seeds=10,
                 corruption=dict(error_rates=[0.0], no_heuristic_baseline=False),
                 evaluation=dict(every=5000, episodes=2),
                 algorithms=[dict(name="sac", label="SAC", hyperparameters=dict(total_timesteps=60000)),
                             dict(name="ppo", label="PPO", hyperparameters=dict(
                                 total_timesteps=65536, num_envs=8, num_steps=128, eval_every=8192))])
    sac_chunk, ppo_chunk = planned(study)
    probes = []

    def timed(chunk, process):
        probes.append(chunk)
        return RunResult("x", dict(chunk=dict(compile_s=0.0, train_s=1.0, batch=chunk.batch)),
                         {"eval/length": np.array([50.0])}), 1.0

    monkeypatch.setattr(estimate, "trained_apart", timed)
    result = estimate.estimate_study([sac_chunk, ppo_chunk], 1)
    sac_probe, ppo_probe = probes
    for probe in probes:
        units = sum(estimate.trained_units(r.config) for r in probe.runs)
        assert 0 < units <= estimate.PROBE_UNITS and probe.batch == probe.vmap_runs == len(probe.runs)
    assert len(sac_probe.runs) == 4096 // 600 and sac_probe.runs[0].config.total_timesteps == 600
    assert len(ppo_probe.runs) == 4096 // 1024 and estimate.trained_units(ppo_probe.runs[0].config) == 1024
    # each probed run's time is a tenth of its group's: 10 runs side by side per probed run
    sac_time, ppo_time = (result.chunks[c.chunk_id].train_s for c in (sac_chunk, ppo_chunk))
    assert sac_time == pytest.approx((60000 + 12 * 2 * 50) / (600 + 2 * 50) * 10 / 6)
    assert ppo_time == pytest.approx((65536 + 8 * 2 * 50) / (1024 + 2 * 50) * 10 / 4)
    assert "SAC 1% x 6 runs, PPO 3% x 4 runs" in result.describe()
