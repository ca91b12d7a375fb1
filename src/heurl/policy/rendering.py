"""``heurl policy render``: one episode of a stored policy as an animation, or a still image.

Frozen Lake: the grid (holes dark, goal green), the heuristic's route in red, the agent and the cells
it crossed. Point Maze: top-down walls, the heuristic's region tinted, the goal's 0.45 m disc, the
ball and its path. An environment with neither picture gets a still image: the run's learning curve
and the rendered episode's outcome. Frames are drawn with matplotlib and written with imageio
(GIF through Pillow; MP4 through imageio-ffmpeg, ``pip install 'heurl[video]'``).

The episode is the first of the policy's stored evaluation (its own key), or with ``seed`` one drawn
from ``jax.random.key(seed)``.
"""

from __future__ import annotations

import importlib.util
from pathlib import Path

import jax
import jax.numpy as jnp
import matplotlib

matplotlib.use("Agg")
import imageio.v3 as iio  # noqa: E402
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from heurl.algos import policy_episodes  # noqa: E402
from heurl.analysis.trajectories import draw_maze  # noqa: E402
from heurl.envs.frozen_lake import FrozenLake  # noqa: E402
from heurl.errors import ConfigError  # noqa: E402
from heurl.policy.stored import StoredRun  # noqa: E402
from heurl.study.atomic import atomic_write_bytes, temporary_name  # noqa: E402

MAX_FRAMES = 200  # longer episodes show every k-th step
FRAME_MS = 100
FORMATS = (".gif", ".mp4", ".png")
LETTER_COLORS = {"S": "#dbe9f6", "F": "#dbe9f6", "H": "#1f2d3d", "G": "#4caf50"}


def rendered_episode(run: StoredRun, which: str = "final",
                     seed: int | None = None) -> tuple[np.ndarray | None, dict]:
    """The positions of one episode, start included, ``[steps + 1, ...]``, and its totals.

    A position is the Frozen Lake cell, or Point Maze's ball and goal ``(x, y, goal x, goal y)``; None
    for an environment without a picture."""
    env, heuristic = run.build()
    setup, policy = run.setup(), run.policy_of(which)
    key = jax.random.key(seed) if seed is not None else run.evaluation_key(which)
    if key is None:
        raise ConfigError("--seed", f"the {which} policy has no stored evaluation to show", "give a seed")
    if seed is None:  # the stored evaluation's first episode
        key = jax.random.split(key, run.spec.config.eval_episodes)[0]
    position = picture_position(env)
    totals, path = jax.jit(lambda k: policy_episodes.play_episode(
        env, heuristic, run.spec.heuristic_params, k, lambda key, obs: setup.act(policy, obs, key, True),
        position))(key)
    totals = {k: np.asarray(v) for k, v in jax.device_get(totals).items()}
    steps = int(totals["length"])
    return (None if path is None else np.asarray(path)[:steps + 1]), totals


def picture_position(env):
    if isinstance(env, FrozenLake):
        return lambda state: state.pos[None]
    if hasattr(env, "maze_map"):
        return lambda state: jnp.concatenate([state.ball_xy, state.goal])
    return None


def route_of(run: StoredRun, env):
    heuristic = run.task.heuristic
    return heuristic.route(env, run.task.env.options) if hasattr(heuristic, "route") else None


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


def frames(run: StoredRun, path: np.ndarray, totals: dict, which: str) -> list[np.ndarray]:
    """RGB frames of the episode, one per shown step."""
    env, _ = run.build()
    route = route_of(run, env)
    steps = len(path) - 1
    shown = np.unique(np.linspace(0, steps, min(steps + 1, MAX_FRAMES)).round().astype(int))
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


def still_image(run: StoredRun, totals: dict, which: str) -> np.ndarray:
    """For an environment without a picture: the run's evaluation curve and the rendered episode's outcome."""
    arrays = run.result.arrays
    fig, ax = plt.subplots(figsize=(5, 3.4), dpi=80)
    ax.plot(arrays["eval/x"], arrays["eval/task_return"], marker="o", ms=3)
    ax.axvline(run.x(which), color="tab:red", lw=1, ls="--", label=f"{which} policy")
    ax.set_xlabel(f"training {run.result.record.get('budget_unit', 'budget')}")
    ax.set_ylabel("evaluation task return")
    ax.legend(fontsize=8)
    ax.set_title(f"{run.spec.label}, {run.spec.condition.label}, seed {run.spec.seed}: an episode of "
                 f"{int(totals['length'])} steps, return {float(totals['task_return']):.3g}", fontsize=8)
    fig.tight_layout()
    fig.canvas.draw()
    image = np.asarray(fig.canvas.buffer_rgba())[..., :3].copy()
    plt.close(fig)
    return image


def render_policy(directory: str | Path, run_id: str, out: str | Path, which: str = "final",
                  seed: int | None = None, code: str | None = None) -> Path:
    """Write the episode to ``out`` (.gif, .mp4, or .png for the last frame); return the path written,
    which ends in .png where the environment has no picture. ``code``: the folder of the study's own
    Python files (``heurl.study.study_code``)."""
    out = Path(out)
    if out.suffix.lower() not in FORMATS:
        raise ConfigError("--out", f"cannot write {out.suffix or 'a file without suffix'}",
                          f"end the file name in {', '.join(FORMATS)}")
    if out.suffix.lower() == ".mp4" and importlib.util.find_spec("imageio_ffmpeg") is None:
        raise ConfigError("--out", "writing .mp4 needs imageio-ffmpeg",
                          "pip install 'heurl[video]', or write a .gif")
    run = StoredRun.load(directory, run_id, code)
    path, totals = rendered_episode(run, which, seed)
    if path is None:
        image = still_image(run, totals, which)
        return atomic_write_bytes(out.with_suffix(".png"), iio.imwrite("<bytes>", image, extension=".png"))
    images = frames(run, path, totals, which)
    suffix = out.suffix.lower()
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

