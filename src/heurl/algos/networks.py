"""Network pieces shared by the deep learners, and PPO's agent (also HEPO's).

``Agent`` is CleanRL's PPO agent: separate actor and critic MLPs (64-64 tanh, orthogonal init).

``DrQEncoder`` is DrQ-v2's image encoder (Yarats et al. 2021, facebookresearch/drqv2 ``Encoder``
and the trunk in front of its actor and critic): four 3x3 convolutions of 32 channels with strides
2, 1, 1, 1, no padding, ReLU after each; then Linear -> LayerNorm -> tanh to ``feature_dim`` (50).
"Adjusted to suit this environment" (errors.md §4): the input is Point Maze's top-down map image in
[0, 1] with channels walls, ball, goal, centred to [-0.5, 0.5] as DrQ-v2 centres pixels/255; no
frame stacking, since velocity is in the vector observation.
"""

from __future__ import annotations

import math

import flax.linen as nn
import jax
import jax.numpy as jnp
import numpy as np

from heurl.envs.point_maze import MapObservation


def orthogonal(scale: float):
    """``jax.nn.initializers.orthogonal``, its QR done by Gram-Schmidt in plain JAX.

    The same draws give the same matrix up to rounding: Q of the QR of a Gaussian matrix with R's
    diagonal positive, over the kernel flattened to (inputs, outputs) as the stock initializer does.
    LAPACK's batched QR, which the stock initializer calls once a study vmaps ``train`` over runs,
    can deadlock XLA:CPU's thread pool (jaxlib 0.10.2, two cores).
    """
    def init(key, shape, dtype=jnp.float32):
        rows, cols = math.prod(shape[:-1]), shape[-1]
        z = jax.random.normal(key, (max(rows, cols), min(rows, cols)), dtype)

        def column(j, q):
            v = z[:, j]
            earlier = jnp.arange(z.shape[1]) < j
            for _ in range(2):  # projecting out twice keeps Gram-Schmidt orthogonal to rounding
                v = v - q @ jnp.where(earlier, q.T @ v, 0.0)
            return q.at[:, j].set(v / jnp.linalg.norm(v))

        q = jax.lax.fori_loop(0, z.shape[1], column, jnp.zeros_like(z))
        return (scale * (q.T if rows < cols else q)).reshape(shape)
    return init


class DrQEncoder(nn.Module):
    feature_dim: int = 50

    @nn.compact
    def __call__(self, image: jax.Array) -> jax.Array:
        x = image - 0.5
        relu_gain = orthogonal(math.sqrt(2.0))  # DrQ-v2's weight_init for convolutions
        for stride in (2, 1, 1, 1):
            x = nn.relu(nn.Conv(32, (3, 3), strides=(stride, stride), padding="VALID", kernel_init=relu_gain,
                                bias_init=nn.initializers.zeros)(x))
        x = x.reshape(*x.shape[:-3], -1)
        x = nn.Dense(self.feature_dim, kernel_init=orthogonal(1.0))(x)
        return jnp.tanh(nn.LayerNorm()(x))


def conv_output_size(size: int) -> int:
    """Spatial size after the encoder's convolutions: floor((size - 3) / 2) + 1, then minus 2 three times."""
    return (size - 3) // 2 + 1 - 6


class MLP(nn.Module):
    """CleanRL's 64-64 tanh network with orthogonal init (sqrt 2; the head's own scale), zero biases."""

    features: int
    head_scale: float

    @nn.compact
    def __call__(self, x):
        def dense(width, scale):
            return nn.Dense(width, kernel_init=orthogonal(scale), bias_init=nn.initializers.zeros)

        x = jnp.tanh(dense(64, np.sqrt(2.0))(x))
        x = jnp.tanh(dense(64, np.sqrt(2.0))(x))
        return dense(self.features, self.head_scale)(x)


class Agent(nn.Module):
    """Separate actor and critic MLPs. Continuous actions: the actor gives the mean, beside a
    state-independent log-std, initially 0. Discrete actions: the actor gives the logits (CleanRL's
    ``ppo.py``), and the log-std is None. ``critics > 1`` gives one value per reward stream, stacked on
    the last axis (HEPO's task and heuristic values): as heads of the one critic MLP, or with
    ``separate_critics`` each from a critic MLP of its own (the HEPO code's ``separate`` option)."""

    action_dim: int
    discrete: bool = False
    critics: int = 1
    separate_critics: bool = False

    @nn.compact
    def __call__(self, obs):
        x = (jnp.concatenate([obs.vector, DrQEncoder()(obs.image)], -1) if isinstance(obs, MapObservation)
             else obs)
        if self.critics == 1:
            value = MLP(1, 1.0, name="critic")(x)[..., 0]
        elif self.separate_critics:
            value = jnp.stack([MLP(1, 1.0, name="critic" if i == 0 else f"critic_{i}")(x)[..., 0]
                               for i in range(self.critics)], axis=-1)
        else:
            value = MLP(self.critics, 1.0, name="critic")(x)
        if self.discrete:
            return MLP(self.action_dim, 0.01, name="actor")(x), None, value
        mean = MLP(self.action_dim, 0.01, name="actor_mean")(x)
        log_std = self.param("actor_logstd", nn.initializers.zeros, (self.action_dim,))
        return mean, log_std, value
