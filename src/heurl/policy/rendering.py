"""``heurl policy render``: one episode of a stored policy as an animation, or a still image.

Frozen Lake: the grid (holes dark, goal green), the heuristic's route in red, the agent and the cells
it crossed. Point Maze: top-down walls, the heuristic's region tinted, the goal's 0.45 m disc, the
ball and its path. An environment with a ``render_frame(state) -> RGB array`` method: its own frames.
Any other environment: the episode drawn as it unfolds, a timeline of the observations (the
observation index of a ``Discrete`` task, each component of a ``Box`` one), the actions and the
rewards. Frames are drawn with matplotlib and written with imageio (GIF through Pillow; MP4 through
imageio-ffmpeg, ``pip install 'heurl[video]'``), always in the format and under the name asked for.

The episode is the first of the policy's stored evaluation (its own key), or with ``seed`` one drawn
from ``jax.random.key(seed)``.
"""

from __future__ import annotations

import dataclasses
import importlib.util
from pathlib import Path
from typing import Any

import jax
import jax.numpy as jnp
import matplotlib
from flax import struct
from jax.flatten_util import ravel_pytree

matplotlib.use("Agg")
import imageio.v3 as iio  # noqa: E402
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from heurl.algos import policy_episodes  # noqa: E402
from heurl.algos.skeleton import Policy  # noqa: E402
from heurl.analysis.figures import route_cells  # noqa: E402
from heurl.analysis.trajectories import draw_maze  # noqa: E402
from heurl.envs.core import Discrete  # noqa: E402
from heurl.envs.frozen_lake import FrozenLake  # noqa: E402
from heurl.envs.observed import ObservedEnv  # noqa: E402
from heurl.errors import ConfigError  # noqa: E402
from heurl.heuristics.registry import NoHeuristic  # noqa: E402
from heurl.policy.programs import compiled_program  # noqa: E402
from heurl.policy.stored import StoredRun  # noqa: E402
from heurl.study.storage.atomic import atomic_write_bytes, temporary_name  # noqa: E402

MAX_FRAMES = 200  # longer episodes show every k-th step
FRAME_MS = 100
FORMATS = (".gif", ".mp4", ".png")
LETTER_COLORS = {"S": "#dbe9f6", "F": "#dbe9f6", "H": "#1f2d3d", "G": "#4caf50"}


def played_episode(run: StoredRun, env, heuristic, which: str, seed: int | None, position,
                   what: tuple) -> tuple[dict, jax.Array | None]:
    """One episode of the stored policy on ``env`` (``policy_episodes.play_episode``): its totals and
    the ``position`` of each state. The policy acts through its algorithm's ``act`` as its evaluations
    did (the one place rendering asks the algorithm for actions), in a program compiled once for every
    policy of its shape and ``what`` it records (``programs.compiled_program``)."""
    act, policy_env = run.setup().act, run.build()[0]

    def episode(config, params, heuristic_params, key):
        policy = Policy(config, policy_env, params)
        return policy_episodes.play_episode(env, heuristic, heuristic_params, key,
                                            lambda k, obs: act(policy, obs, k, True), position)

    args = (run.spec.config, run.policy_of(which).params, run.spec.heuristic_params,
            episode_key(run, which, seed))
    totals, path = compiled_program(run, what, episode, *args)(*args)
    return {k: np.asarray(v) for k, v in jax.device_get(totals).items()}, path


def episode_key(run: StoredRun, which: str, seed: int | None) -> jax.Array:
    key = jax.random.key(seed) if seed is not None else run.evaluation_key(which)
    if key is None:
        raise ConfigError("--seed", f"the {which} policy has no stored evaluation to show", "give a seed")
    if seed is None:  # the stored evaluation's first episode
        key = jax.random.split(key, run.spec.config.eval_episodes)[0]
    return key


def rendered_episode(run: StoredRun, which: str = "final",
                     seed: int | None = None) -> tuple[np.ndarray | None, dict]:
    """The positions of one episode, start included, ``[steps + 1, ...]``, and its totals.

    A position is the Frozen Lake cell, or Point Maze's ball and goal ``(x, y, goal x, goal y)``; None
    for an environment without a map (``recorded_episode`` records those)."""
    env, heuristic = run.build()
    position = picture_position(getattr(env, "unwrapped", env))  # a potential_table's ObservedEnv too
    totals, path = played_episode(run, env, heuristic, which, seed, position,
                                  ("map episode", position is not None))
    steps = int(totals["length"])
    return (None if path is None else np.asarray(path)[:steps + 1]), totals


def picture_position(env):
    if isinstance(env, FrozenLake):
        return lambda state: state.pos[None]
    if hasattr(env, "maze_map"):
        return lambda state: jnp.concatenate([state.ball_xy, state.goal])
    return None


@struct.dataclass
class RecordedState:
    inner: Any  # ObservedEnv's state: the task's own, its observation and the action that reached it
    reward: jax.Array  # of the step that reached it (0 after a reset)


class Recorded:
    """The task with each state also holding its observation, action and reward, to draw the episode.
    It steps exactly as the task does, so the episode is the one the stored evaluation played."""

    def __init__(self, env):
        self.env = ObservedEnv(env)

    def __getattr__(self, name):
        if name in ("env", "step_autoreset"):  # a fused step would pass the recording by
            raise AttributeError(name)
        return getattr(self.env, name)

    def reset(self, key):
        obs, state = self.env.reset(key)
        return obs, RecordedState(state, jnp.float32(0.0))

    def step(self, key, state: RecordedState, action):
        obs, inner, reward, *rest = self.env.step(key, state.inner, action)
        return (obs, RecordedState(inner, jnp.asarray(reward, jnp.float32)), reward, *rest)


@dataclasses.dataclass
class Episode:
    """One recorded episode, start included: ``[steps + 1]`` rows (the start's action and reward are 0)."""

    observations: np.ndarray  # [steps + 1] indices, or [steps + 1, components]
    actions: np.ndarray  # [steps + 1] or [steps + 1, components]
    rewards: np.ndarray  # [steps + 1]
    states: list | None  # the task's own states, where it draws them (render_frame)
    totals: dict
    discrete: bool  # Discrete observations


def recorded_episode(run: StoredRun, which: str = "final", seed: int | None = None) -> Episode:
    """The episode of ``rendered_episode`` with what the agent saw, did and was paid at every step,
    and the task's own states where it draws them itself."""
    task_env = dataclasses.replace(run.task.env, observed=False).build()
    draws_itself = callable(getattr(task_env, "render_frame", None))
    recording = Recorded(task_env)

    def recorded(state: RecordedState):  # one flat row per step: the scan stacks arrays only
        return (state.inner.obs, state.inner.action, state.reward, state.inner.inner if draws_itself else ())

    _, example = jax.eval_shape(recording.reset, jax.random.key(0))
    _, unravel = ravel_pytree(jax.tree.map(lambda x: jnp.zeros(x.shape, x.dtype), recorded(example)))
    # the heuristic changes no action or reward: the episode replays without it
    no_heuristic = NoHeuristic().build(task_env, {})
    totals, path = played_episode(run, recording, no_heuristic, which, seed,
                                  lambda state: ravel_pytree(recorded(state))[0],
                                  ("recorded episode", draws_itself))
    rows = [unravel(jnp.asarray(row)) for row in np.asarray(path)[:int(totals["length"]) + 1]]
    column = lambda i: np.stack([np.asarray(row[i]) for row in rows])  # noqa: E731
    return Episode(column(0), column(1), column(2), [row[3] for row in rows] if draws_itself else None,
                   totals, isinstance(task_env.observation_space, Discrete))


def draw_frozen_lake(ax, env: FrozenLake, route, cells: np.ndarray) -> None:
    for r, row in enumerate(env.desc):
        for c, letter in enumerate(row):
            ax.add_patch(plt.Rectangle((c, r), 1, 1, color=LETTER_COLORS[letter], ec="white", lw=1))
            if letter in "SG":
                ax.text(c + 0.5, r + 0.5, letter, ha="center", va="center", fontsize=9, weight="bold")
    if route:
        rr, cc = zip(*route)
        ax.plot(np.array(cc) + 0.5, np.array(rr) + 0.5, color="tab:red", lw=2, alpha=0.7)
    rows, cols = np.divmod(cells.astype(int), env.ncol)
    ax.plot(cols + 0.5, rows + 0.5, color="tab:blue", lw=1.5, alpha=0.6)
    ax.add_patch(plt.Circle((cols[-1] + 0.5, rows[-1] + 0.5), 0.35, fc="tab:blue", ec="white", zorder=4))
    ax.set_xlim(0, env.ncol)
    ax.set_ylim(env.nrow, 0)
    ax.set_aspect("equal")
    ax.set_xticks([])
    ax.set_yticks([])


def draw_point_maze(ax, env, region, path: np.ndarray) -> None:
    from heurl.envs.point_maze import GOAL_RADIUS

    draw_maze(ax, env.maze_map, region or ())
    ax.add_patch(plt.Circle(tuple(path[-1, 2:]), GOAL_RADIUS, color="tab:green", alpha=0.5))
    ax.plot(path[:, 0], path[:, 1], color="tab:blue", lw=1.2, alpha=0.7)
    ax.add_patch(plt.Circle(tuple(path[-1, :2]), 0.12, fc="tab:blue", ec="white", zorder=4))


def shown_steps(steps: int, still: bool = False) -> np.ndarray:
    """The steps of a ``steps``-step episode that get a frame: every k-th one and the last, at most
    ``MAX_FRAMES``; for a ``still`` image only the last (the whole episode)."""
    if still:
        return np.array([steps])
    return np.unique(np.linspace(0, steps, min(steps + 1, MAX_FRAMES)).round().astype(int))


def frames(run: StoredRun, path: np.ndarray, totals: dict, which: str,
           still: bool = False) -> list[np.ndarray]:
    """RGB frames of the episode, one per shown step (``shown_steps``)."""
    env = dataclasses.replace(run.task.env, observed=False).build()
    route = route_cells(run.task, env)
    steps = len(path) - 1
    shown = shown_steps(steps, still)
    size = (4.0, 4.4) if isinstance(env, FrozenLake) else (4.4, 4.8)
    fig, ax = plt.subplots(figsize=size, dpi=80)
    outcome = "reached the goal" if totals["success"] else "did not reach the goal"
    images = []
    for t in shown:
        ax.clear()
        if isinstance(env, FrozenLake):
            draw_frozen_lake(ax, env, route, path[:t + 1, 0])
        else:
            draw_point_maze(ax, env, route, path[:t + 1])
        ax.set_title(f"{run.spec.label}, {run.spec.condition.label}, seed {run.spec.seed}\n"
                     f"{which} policy, step {t}/{steps}" + (f": {outcome}" if t == steps else ""), fontsize=8)
        fig.canvas.draw()
        images.append(np.asarray(fig.canvas.buffer_rgba())[..., :3].copy())
    plt.close(fig)
    return images


MAX_COMPONENTS = 8  # of a Box observation drawn; more would be unreadable lines


def timeline_frames(run: StoredRun, episode: Episode, which: str, still: bool = False) -> list[np.ndarray]:
    """The episode as it unfolds: observations, actions and rewards against the step, a frame per
    shown step (the last frame shows the whole episode)."""
    steps = len(episode.rewards) - 1
    shown = shown_steps(steps, still)
    fig, axes = plt.subplots(3, 1, figsize=(5.6, 4.8), dpi=80, sharex=True,
                             gridspec_kw={"height_ratios": (2, 1, 1)})
    outcome = "solved" if episode.totals["success"] else "not solved"
    observations = episode.observations.reshape(steps + 1, -1)
    components = observations.shape[1]
    actions = episode.actions.reshape(steps + 1, -1)
    images = []
    for t in shown:
        for ax in axes:
            ax.clear()
            ax.grid(alpha=0.3)
        x = np.arange(t + 1)
        if episode.discrete:
            axes[0].step(x, observations[:t + 1, 0], where="post", marker="o", ms=3)
            axes[0].set_ylabel("observation")
        else:
            for c in range(min(components, MAX_COMPONENTS)):
                axes[0].plot(x, observations[:t + 1, c], label=f"obs[{c}]")
            axes[0].legend(fontsize=6, loc="upper left", ncol=min(4, components))
            axes[0].set_ylabel("observation"
                               + (f" (first {MAX_COMPONENTS})" if components > MAX_COMPONENTS else ""))
        for c in range(min(actions.shape[1], MAX_COMPONENTS)):
            axes[1].step(x[1:], actions[1:t + 1, c], where="post", marker=".", ms=3)
        axes[1].set_ylabel("action")
        axes[2].bar(x[1:], episode.rewards[1:t + 1], width=0.8, color="tab:green")
        axes[2].set_ylabel("reward")
        axes[2].set_xlabel("step")
        axes[2].set_xlim(-0.5, steps + 0.5)
        # the whole episode's range from the first frame on, so that frames do not rescale; bars from 0
        for ax, values, floor in ((axes[0], observations, None), (axes[1], actions[1:], None),
                                  (axes[2], episode.rewards[1:], 0.0)):
            low, high = (float(np.min(values)), float(np.max(values))) if values.size else (0.0, 1.0)
            if floor is not None:
                low, high = min(low, floor), max(high, floor)
            pad = 0.05 * (high - low) or 0.5
            ax.set_ylim(low - pad, high + pad)
        axes[0].set_title(f"{run.spec.label}, {run.spec.condition.label}, seed {run.spec.seed}\n"
                          f"{which} policy, step {t}/{steps}, "
                          f"return {float(np.sum(episode.rewards[1:t + 1])):.3g}"
                          + (f": {outcome}" if t == steps else ""), fontsize=8)
        fig.tight_layout()
        fig.canvas.draw()
        images.append(np.asarray(fig.canvas.buffer_rgba())[..., :3].copy())
    plt.close(fig)
    return images


def own_frames(env, episode: Episode, still: bool = False) -> list[np.ndarray]:
    """The environment's own pictures of the episode's states (``render_frame(state)``)."""
    steps = len(episode.states) - 1
    shown = shown_steps(steps, still)
    images = []
    for t in shown:
        image = np.asarray(env.render_frame(episode.states[t]))
        if image.ndim != 3 or image.shape[-1] not in (3, 4) or (images and image.shape != images[0].shape):
            raise ConfigError("render_frame", f"returned an array of shape {image.shape}",
                              "return one RGB image (height, width, 3) of the same size for every state")
        if image.dtype != np.uint8:  # floats in [0, 1], as matplotlib's images
            image = (np.clip(image, 0.0, 1.0) * 255).round().astype(np.uint8)
        images.append(image[..., :3])
    return images


def render_policy(directory: str | Path, run_id: str, out: str | Path, which: str = "final",
                  seed: int | None = None, code: str | None = None) -> Path:
    """Write the episode to ``out`` (.gif, .mp4, or .png for the last frame); return ``out``. ``code``: the
    folder of the study's own Python files (``heurl.study.storage.study_code``)."""
    out = Path(out)
    if out.suffix.lower() not in FORMATS:
        raise ConfigError("--out", f"cannot write {out.suffix or 'a file without suffix'}",
                          f"end the file name in {', '.join(FORMATS)}")
    if out.suffix.lower() == ".mp4" and importlib.util.find_spec("imageio_ffmpeg") is None:
        raise ConfigError("--out", "writing .mp4 needs imageio-ffmpeg",
                          "pip install 'heurl[video]', or write a .gif")
    run = StoredRun.load(directory, run_id, code)
    env = dataclasses.replace(run.task.env, observed=False).build()
    suffix = out.suffix.lower()
    still = suffix == ".png"  # the last frame only
    if picture_position(env) is not None:
        path, totals = rendered_episode(run, which, seed)
        images = frames(run, path, totals, which, still)
    else:
        episode = recorded_episode(run, which, seed)
        images = (own_frames(env, episode, still) if episode.states is not None
                  else timeline_frames(run, episode, which, still))
    if suffix == ".png":
        return atomic_write_bytes(out, iio.imwrite("<bytes>", images[-1], extension=".png"))
    if suffix == ".gif":
        return atomic_write_bytes(out, iio.imwrite("<bytes>", np.stack(images), extension=".gif",
                                                   duration=FRAME_MS, loop=0))
    # ffmpeg writes to a file: into a temporary one beside ``out``, renamed into place when whole
    tmp = temporary_name(out)
    try:
        iio.imwrite(tmp, np.stack(images), plugin="FFMPEG", fps=1000 // FRAME_MS)
        return atomic_write_bytes(out, tmp.read_bytes())
    finally:
        tmp.unlink(missing_ok=True)

