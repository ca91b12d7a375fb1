"""Network pieces shared by the deep learners.

``DrQEncoder`` is DrQ-v2's image encoder (Yarats et al. 2021, facebookresearch/drqv2 ``Encoder``
and the trunk in front of its actor and critic): four 3x3 convolutions of 32 channels with strides
2, 1, 1, 1, no padding, ReLU after each; then Linear -> LayerNorm -> tanh to ``feature_dim`` (50).
"Adjusted to suit this environment" (errors.md §4): the input is Point Maze's top-down map image in
[0, 1] with channels walls, ball, goal, centred to [-0.5, 0.5] as DrQ-v2 centres pixels/255; no
frame stacking, since velocity is in the vector observation.
"""

from __future__ import annotations

import flax.linen as nn
import jax
import jax.numpy as jnp


class DrQEncoder(nn.Module):
    feature_dim: int = 50

    @nn.compact
    def __call__(self, image: jax.Array) -> jax.Array:
        x = image - 0.5
        relu_gain = nn.initializers.orthogonal(jnp.sqrt(2.0))  # DrQ-v2's weight_init for convolutions
        for stride in (2, 1, 1, 1):
            x = nn.relu(nn.Conv(32, (3, 3), strides=(stride, stride), padding="VALID", kernel_init=relu_gain,
                                bias_init=nn.initializers.zeros)(x))
        x = x.reshape(*x.shape[:-3], -1)
        x = nn.Dense(self.feature_dim, kernel_init=nn.initializers.orthogonal(1.0))(x)
        return jnp.tanh(nn.LayerNorm()(x))


def conv_output_size(size: int) -> int:
    """Spatial size after the encoder's convolutions: floor((size - 3) / 2) + 1, then minus 2 three times."""
    return (size - 3) // 2 + 1 - 6
