"""Point Maze physics: the MuJoCo model Gymnasium-Robotics builds for a maze, and two engines for it.

The model (Gymnasium-Robotics' ``assets/point/point.xml`` plus ``Maze.make_maze``): a ball of radius
0.1 m and density 1000 on two slide joints (x, y) with damping 1, driven by two motors of gear 100;
one box per wall cell; a ground plane; no gravity; Euler integration at 0.01 s; frictionless
(``condim=1``) soft contacts with MuJoCo's default solref/solimp and a margin of 0.002 per geom.

Both engines advance ``(xy, velocity, control) -> (xy, velocity)`` by one ``mj_step``:

* ``AnalyticPhysics`` writes that one step out in closed form in JAX. The model is simple enough for
  this to be exact: the mass matrix is ``m I``, only the (at most four) wall boxes around the grid
  vertex nearest the ball can touch it, and MuJoCo's constraint solver minimises a convex piecewise
  quadratic whose minimiser we find by trying every set of active contacts. Needs no MuJoCo at all.
* ``MjxPhysics`` runs ``mujoco.mjx.step`` on the compiled model.

The ball-ground contact is left out of both: the ball has no z joint, so that contact's Jacobian row
is zero and it exerts no force.
"""

from __future__ import annotations

import itertools
import math
from dataclasses import dataclass

import jax
import jax.numpy as jnp
import numpy as np

from heurl.envs.point_maze_maps import CELL_SIZE, WALL
from heurl.errors import ConfigError


@dataclass(frozen=True)
class PointModel:
    """The numbers in Gymnasium-Robotics' point.xml (and MuJoCo's defaults) that decide the dynamics."""

    timestep: float = 0.01
    damping: float = 1.0  # N s/m on each slide joint
    gear: float = 100.0  # N per unit of control
    ball_radius: float = 0.1
    density: float = 1000.0
    geom_margin: float = 0.002  # on every geom; a contact is active below the sum of both margins
    solref: tuple[float, float] = (0.02, 1.0)  # MuJoCo default: time constant, damping ratio
    solimp: tuple[float, ...] = (0.9, 0.95, 0.001, 0.5, 2.0)  # MuJoCo default: dmin, dmax, width, mid, power
    wall_height: float = 0.4  # PointMazeEnv's maze_height

    @property
    def mass(self) -> float:
        return self.density * 4.0 / 3.0 * math.pi * self.ball_radius**3

    @property
    def contact_margin(self) -> float:
        return 2 * self.geom_margin


POINT = PointModel()


def point_maze_mjcf(maze_map, model: PointModel = POINT) -> str:
    """The MJCF Gymnasium-Robotics generates for ``maze_map`` (without its textures, materials and
    lights, which only affect rendering)."""
    return _mjcf(maze_map, model, ball_radius=model.ball_radius, margin=model.geom_margin, ball_mass=None,
                 ground_contype=1)


def _mjcf(maze_map, model: PointModel, *, ball_radius, margin, ball_mass, ground_contype) -> str:
    nrow, ncol = len(maze_map), len(maze_map[0])
    half_height = model.wall_height / 2 * CELL_SIZE
    walls = []
    for i, row in enumerate(maze_map):
        for j, value in enumerate(row):
            if value == WALL:
                x, y = cell_center_xy(i, j, nrow, ncol)
                walls.append(f'    <geom name="block_{i}_{j}" type="box" pos="{x} {y} {half_height}" '
                             f'size="{0.5 * CELL_SIZE} {0.5 * CELL_SIZE} {half_height}" '
                             f'contype="1" conaffinity="1" rgba="0.7 0.5 0.3 1.0"/>')
    mass = "" if ball_mass is None else f' mass="{ball_mass!r}"'
    solref = " ".join(map(str, model.solref))
    solimp = " ".join(map(str, model.solimp))
    return f"""<mujoco model="point_maze">
  <compiler inertiafromgeom="true" angle="radian"/>
  <option timestep="{model.timestep}" gravity="0 0 0" iterations="20" integrator="Euler"/>
  <default>
    <joint damping="{model.damping}" limited="false"/>
    <geom friction=".5 .1 .1" density="{model.density}" margin="{margin}" condim="1" contype="2"
          conaffinity="1" solref="{solref}" solimp="{solimp}"/>
  </default>
  <worldbody>
    <geom name="ground" size="40 40 0.25" pos="0 0 -0.1" type="plane" contype="{ground_contype}"
          conaffinity="0"/>
    <body name="particle" pos="0 0 0">
      <geom name="particle_geom" type="sphere" size="{ball_radius}"{mass} rgba="0.0 0.0 1.0 0.0" contype="1"/>
      <site name="particle_site" pos="0.0 0.0 0.0" size="0.2" rgba="0.3 0.6 0.3 1"/>
      <joint name="ball_x" type="slide" pos="0 0 0" axis="1 0 0"/>
      <joint name="ball_y" type="slide" pos="0 0 0" axis="0 1 0"/>
    </body>
{chr(10).join(walls)}
    <site name="target" pos="0 0 {half_height}" size="{0.2 * CELL_SIZE}" rgba="1 0 0 0.7" type="sphere"/>
  </worldbody>
  <actuator>
    <motor name="motor_x" joint="ball_x" ctrlrange="-1.0 1.0" ctrllimited="true" gear="{model.gear}"/>
    <motor name="motor_y" joint="ball_y" ctrlrange="-1.0 1.0" ctrllimited="true" gear="{model.gear}"/>
  </actuator>
</mujoco>
"""


def cell_center_xy(row, col, nrow: int, ncol: int):
    """Gymnasium-Robotics' ``cell_rowcol_to_xy``: the origin is the map centre, y points up (row 0 on top)."""
    return (col + 0.5) * CELL_SIZE - ncol * CELL_SIZE / 2, nrow * CELL_SIZE / 2 - (row + 0.5) * CELL_SIZE


class AnalyticPhysics:
    """One MuJoCo step of the point-maze model, written out in JAX (see the module docstring)."""

    # Every subset of the four candidate contacts, as 0/1 rows: the candidate active sets.
    _ACTIVE_SETS = np.array(list(itertools.product((0.0, 1.0), repeat=4)))

    def __init__(self, maze_map, model: PointModel = POINT):
        self.model = model
        self.nrow, self.ncol = len(maze_map), len(maze_map[0])
        self._walls = jnp.asarray([[v == WALL for v in row] for row in maze_map])
        tc, ratio = max(model.solref[0], 2 * model.timestep), model.solref[1]  # MuJoCo's refsafe rule
        dmax = model.solimp[1]
        # MuJoCo's reference acceleration aref = -b v - k imp (dist - margin) for "standard" solref.
        self._b = 2.0 / (dmax * tc)
        self._k = 1.0 / (dmax**2 * tc**2 * ratio**2)

    def step(self, xy: jax.Array, velocity: jax.Array, control: jax.Array):
        m, h = self.model.mass, self.model.timestep
        free_accel = (self.model.gear * control - self.model.damping * velocity) / m
        normal, dist, touching = self._wall_contacts(xy)
        accel = self._constrained_accel(velocity, free_accel, normal, dist, touching)
        # MuJoCo's Euler integrator treats joint damping implicitly: (M + h B) dv = h M qacc.
        velocity = velocity + h * m * accel / (m + h * self.model.damping)
        return xy + h * velocity, velocity

    def _wall_contacts(self, xy):
        """Unit normals (wall -> ball), distances and which of the 4 wall boxes near ``xy`` are in contact.

        The ball plus its margin spans less than a cell, so only the 2x2 cells around the grid vertex
        nearest to it can reach it.
        """
        vertex_col = jnp.round(xy[0] / CELL_SIZE + self.ncol / 2).astype(jnp.int32)
        vertex_row = jnp.round(self.nrow / 2 - xy[1] / CELL_SIZE).astype(jnp.int32)
        rows = vertex_row + jnp.array([-1, -1, 0, 0])
        cols = vertex_col + jnp.array([-1, 0, -1, 0])
        inside = (rows >= 0) & (rows < self.nrow) & (cols >= 0) & (cols < self.ncol)
        is_wall = inside & self._walls[jnp.clip(rows, 0, self.nrow - 1), jnp.clip(cols, 0, self.ncol - 1)]
        center = jnp.stack(cell_center_xy(rows, cols, self.nrow, self.ncol), axis=-1).astype(xy.dtype)
        nearest = jnp.clip(xy, center - 0.5 * CELL_SIZE, center + 0.5 * CELL_SIZE)
        offset = xy - nearest
        gap = jnp.linalg.norm(offset, axis=-1)
        # The ball's centre is never inside a wall (that needs 0.1 m of penetration), so gap > 0 on contact.
        normal = offset / jnp.maximum(gap, 1e-12)[:, None]
        dist = gap - self.model.ball_radius
        return normal, dist, is_wall & (dist < self.model.contact_margin)

    def _impedance(self, violation):
        """MuJoCo's ``getimpedance``: solimp's sigmoid of |dist - margin| / width."""
        dmin, dmax, width, mid, power = self.model.solimp
        x = jnp.abs(violation) / width
        xc = jnp.clip(x, 0.0, 1.0)
        y = jnp.where(xc <= mid, xc**power / mid ** (power - 1),
                      1 - (1 - xc) ** power / (1 - mid) ** (power - 1))
        return jnp.where(x >= 1, dmax, jnp.where(x <= 0, dmin, dmin + y * (dmax - dmin)))

    def _constrained_accel(self, velocity, free_accel, normal, dist, touching):
        """The acceleration MuJoCo's solver converges to: the minimiser over ``a`` of

            m/2 |a - free_accel|^2 + sum_i D_i/2 min(n_i . a - aref_i, 0)^2

        (D_i is ``stiffness`` below, MuJoCo's efc_D). The cost is strictly convex, so its minimiser
        is the best of the minimisers of the quadratics one gets by guessing which contacts are
        active; there are only 16 guesses.
        """
        m = self.model.mass
        violation = dist - self.model.contact_margin
        imp = self._impedance(violation)
        # R = (1 - imp) / imp * diagApprox with diagApprox = 1/m (the ball's inverse weight): D = 1/R.
        stiffness = jnp.where(touching, imp * m / (1 - imp), 0.0)
        aref = -self._b * (normal @ velocity) - self._k * imp * violation
        # Sums over the four contacts written out: arrays over the 16 guesses, which XLA's CPU backend
        # vectorises well (a reduction over an axis of 4 it does not).
        guesses = jnp.asarray(self._ACTIVE_SETS, dtype=stiffness.dtype).T  # [contact, guess]
        nx, ny = normal[:, 0], normal[:, 1]
        hxx = hyy = m
        hxy = 0.0
        bx, by = m * free_accel[0], m * free_accel[1]
        for k in range(4):
            w = guesses[k] * stiffness[k]
            hxx, hxy, hyy = hxx + w * nx[k] * nx[k], hxy + w * nx[k] * ny[k], hyy + w * ny[k] * ny[k]
            bx, by = bx + w * aref[k] * nx[k], by + w * aref[k] * ny[k]
        det = hxx * hyy - hxy * hxy
        ax, ay = (hyy * bx - hxy * by) / det, (hxx * by - hxy * bx) / det  # [guess]
        cost = 0.5 * m * ((ax - free_accel[0]) ** 2 + (ay - free_accel[1]) ** 2)
        for k in range(4):
            cost = cost + 0.5 * stiffness[k] * jnp.minimum(ax * nx[k] + ay * ny[k] - aref[k], 0.0) ** 2
        best = jnp.argmin(cost)
        return jnp.stack([ax[best], ay[best]])


class MjxPhysics:
    """One ``mujoco.mjx.step`` of the compiled model.

    MJX-JAX's sphere-box collider reports no contact at a positive distance, so the margin band
    (0 < dist < 0.004 m) where MuJoCo already pushes would be lost (google-deepmind/mujoco#1473).
    The model handed to MJX therefore folds both margins into the ball's radius, keeping its mass:
    the contact then starts at the same distance and ``dist - margin``, the only quantity the
    contact force depends on, is unchanged. The inert ball-ground contact is switched off.
    """

    def __init__(self, maze_map, model: PointModel = POINT):
        try:  # optional dependencies: the analytic backend needs neither
            import mujoco
            from mujoco import mjx
        except ImportError as err:
            raise ConfigError("physics", f"physics='mjx' needs MuJoCo MJX ({err})",
                              "pip install mujoco==4.0.1 mujoco-mjx==3.17.0, or use physics='analytic'"
                              ) from None

        self._mjx = mjx
        xml = _mjcf(maze_map, model, ball_radius=model.ball_radius + model.contact_margin, margin=0.0,
                    ball_mass=model.mass, ground_contype=0)
        self._model = mjx.put_model(mujoco.MjModel.from_xml_string(xml))
        self._data = mjx.make_data(self._model)

    def step(self, xy: jax.Array, velocity: jax.Array, control: jax.Array):
        data = self._data.replace(qpos=xy, qvel=velocity, ctrl=control)
        data = self._mjx.step(self._model, data)
        return data.qpos, data.qvel


PHYSICS = {"analytic": AnalyticPhysics, "mjx": MjxPhysics}
