"""HEPO and its baselines: one PPO trainer whose ``method`` says what each policy learns from.

HEPO (Lee, Hong and Agrawal, NeurIPS 2024, "Going Beyond Heuristics by Imposing Policy Improvement as a
Constraint"; ``shared/research/hepo.md``) maximizes J(pi) + H(pi) subject to J(pi) >= J(pi_H), where J
sums the task reward r, H the heuristic reward h, and pi_H is a reference policy trained on H alone
at the same time. Its Lagrangian (1 + alpha) J(pi) + H(pi) - alpha J(pi_H) gives pi the advantage
(1 + alpha) A_J + A_H and alpha the gradient J(pi) - J(pi_H).

Every policy here is CleanRL's PPO agent (``heurl.algos.ppo``: the same networks, GAE, clipped losses,
Adam, normalization; the run around them is the run skeleton's, ``heurl.algos.skeleton``, as PPO's)
with two values, one per
reward stream: stream 0 (the task value) and stream 1 (the heuristic value), two heads of its critic
MLP (the HEPO code's default keeps both heads on one trunk; ``separate_critics`` gives each its own
MLP, its ``separate: True``, at 1.5x the network cost). "Critic" below means the value head of one
stream. A method fixes the two streams, which policies there are, which of them collects which
environments, and how each weighs the two streams' advantages:

===========  ============================  ============  ======================  =====================
method       stream 0 / stream 1           policies      pi's weights (0, 1)     reference's weights
===========  ============================  ============  ======================  =====================
j_only       r / 0                         pi            (1, 0)
h_only       0 / h                         pi            (0, 1)
j_plus_h     r / h                         pi            (1, lambda)
pbrs         r + F / 0                     pi            (1, 0)
hurl         r + (1-l) gamma h(s') / 0     pi            (1, 0), discount l gamma
hepo         r / h                         pi, pi_H      (1 + alpha, 1)          pi_H: (0, 1)
hepo_pbrs    r / r + F                     pi, pi_H      (1 + alpha, 1)          pi_H: (0, 1)
eipo         r / h                         pi, pi_E      U_max or own (below)    pi_E: A_E or U_min
===========  ============================  ============  ======================  =====================

Here h = scale * F' is the study's (possibly corrupted) heuristic term of each transition, so h_only is
PPO on the heuristic alone: the task reward never reaches its policy.

PBRS and HuRL read the heuristic as a potential where it is one (a heuristic with a ``potential``, as
Frozen Lake's path, Mountain Car's energy and Acrobot's height are; ``potential_guidance``):

* PBRS (Ng et al. 1999): F = gamma Phi(s') (1 - terminated) - Phi(s) with the task's own potential Phi
  (times ``scale``) and the learner's gamma, Phi = 0 on the state a termination enters (the textbook
  condition under which shaping keeps the optimal policy whatever the episode's length).
* HuRL (Cheng et al. 2021): PPO on r + (1 - l) gamma h(s') (1 - terminated) with discount l gamma, where
  h is value-like (HuRL's premise: h approximates V*, so it lies within the return's range) and l
  follows ``hurl_schedule`` from ``hurl_lambda`` to 1 (the official code's reshaped MDP). h is an affine
  function of the potential (``hurl_value_map``), times ``scale``: ``hurl_h_scale: return_range`` (the
  default) maps the potential's range (``potential_range``: Frozen Lake's path 0.2 .. 28) linearly onto
  the task's return range (the environment's ``return_range``: FL-A's 0 .. 1), so h runs from the lowest
  return at the lowest potential to the highest at the highest; a number c gives h = c Phi.

The study's corruption acts on what the method receives: the sign of F (PBRS) or of h(s') (HuRL) is
flipped, or noise added, with the same draws as the heuristic term's. Where the heuristic is no
potential (Point Maze's region term, a designed reward, Brax's stock reward) both fall back on the
HEPO code's ports: Phi(s) := the heuristic reward of the step that reached s (h_{t-1}; 0 at an
episode's start and at termination), so F = gamma h_t (1 - terminated) - h_{t-1}, and h(s') := h_t.

Two-policy methods (HEPO, EIPO): both policies act on every step; each environment executes the
action of its behaviour policy, and every sample keeps that policy's log-probability and its critics'
advantages. Both policies then take PPO steps on all samples with the clipped importance ratio
pi_new / pi_behaviour (for own samples an ordinary PPO ratio) and their own weights; each policy's
critics learn returns built from its own values on all samples.

* HEPO: environments 0 .. N/2 - 1 always follow pi, the others pi_H (the official split). After the
  update alpha takes one projected step, with Adam as the official code (``adam_alpha_step``):
  alpha <- max(0, alpha + adam(alpha_lr) of clip(g, +-alpha_grad_clip)), each step about alpha_lr in size.
* EIPO (Chen et al. 2022, Eq. of its max and min stages; ``eipo_advantages``): the reference pi_E is
  task-only, and one policy collects all environments per iteration. Max stage (pi_E collects): pi
  takes its clipped step off-policy on U_max = r_E + r_I + alpha A_E^{pi_E}, with pi_E's task critic,
  and pi_E an ordinary PPO step on A_E^{pi_E}. Min stage (pi collects): pi_E takes its step off-policy
  on U_min = (1 + alpha) A_E^{pi} + A_I^{pi} - (r_E + r_I), from pi's critics, and pi an ordinary step
  on its (1 + alpha) A_E + A_I. r_E and r_I are the streams' rewards as the critics learn them; U_max
  and U_min are normalized over the batch as every advantage here. A stage lasts while its objective
  improves: it flips when the mean of its raw U falls below that of the stage's previous iteration (the
  paper's criterion, cleanrl's rule; an iteration that opens a stage has nothing to compare with). The
  run starts in the max stage. alpha (from 0.5) steps as in the official code (rlpyt's
  ``_optimize_agent_minmax`` with ``use_adapt_alpha``, ``alpha_clip=g-0.05,0.05``, ``alpha_lr=0.005``;
  ``eipo_alpha_step``): in every max-stage iteration, before each minibatch's update of the last PPO
  epoch, g = E_mb[min(rho A_E, clip(rho, 1 +- clip_coef) A_E)] with rho = pi / pi_E (pi's parameters of
  the moment) and A_E pi_E's raw (not normalized) GAE task advantage, the clipped surrogate estimate of
  J(pi) - J(pi_E) (``eipo_alpha_estimate``), and alpha <- alpha + eipo_alpha_lr clip(g,
  +-eipo_alpha_clip), unbounded. That is rlpyt's alpha - lr clip(alpha_loss), alpha_loss = -g: alpha
  rises while pi leads pi_E, the opposite of descent on the Lagrangian (whose alpha-gradient is
  J(pi) - J(pi_E)); ``eipo_alpha_sign: descent`` takes the descent sign. Each step is at most
  eipo_alpha_lr * eipo_alpha_clip = 2.5e-4, so alpha moves by at most num_minibatches times that per
  max-stage iteration. The rule heurl had before (one projected descent step on E[rho A_E] with
  normalized A_E as a max stage ends, cleanrl's timing, lr 0.01, clip 1, alpha >= 0) is
  ``eipo_alpha_update: stage_end, eipo_alpha_advantage: normalized, eipo_alpha_sign: descent,
  eipo_alpha_lr: 0.01, eipo_alpha_clip: 1.0, eipo_alpha_floor: 0.0``, bit for bit.

Choices hepo.md leaves open, and the defaults taken here:

* Parameterization (``alpha_form``): ``paper``, (1 + alpha) A_J + A_H with alpha >= 0 (the paper's
  Lagrangian, so alpha = 0 starts as J + H); ``official_v2``, alpha A_J + A_H with alpha >= 0 (the
  maintainers' later code, which starts as pure H). Either way the weighted sum is divided by the sum of
  the weights, a convex combination of the two normalized advantages, so its scale does not grow with
  alpha (the official v1 divides by 1 + alpha, v2 by 1 + alpha too).
* Advantage normalization (``norm_adv``): each stream's advantages are normalized over the whole batch,
  per policy and with its own critics, before they are mixed (the official code), not per minibatch as
  CleanRL does; so a large heuristic cannot drown the task reward by its scale alone.
* Reward normalization (``norm_reward``): each stream is divided by the running standard deviation of
  its own discounted return, as Gymnasium's NormalizeReward would if each stream were its own reward.
* Critic masks: each critic trains on all samples, as the official code does (its mask is computed but
  never applied); the other policy's samples make its returns off-policy, with no correction.
* Minibatches: shuffled over all samples of both halves, so every minibatch mixes them (official v2).
* The estimate of J(pi) - J(pi_H) (HEPO): g = (mean over pi's half - mean over pi_H's half) of the
  batch-normalized task advantages, averaged over both policies' critics, computed before the update
  with the rollout-time critics (official v1; it also takes a median over the last 8 epochs, which is
  left out here: one projected Adam step per iteration on the fresh estimate). Episode returns
  would be the direct estimate but are too rare at these budgets (one episode in 100 steps on Frozen
  Lake); a task advantage exists for every sample.
* alpha starts at ``alpha_init`` (None: 0 for HEPO, as both official versions; 0.5 for EIPO, its paper's).

Records beyond PPO's: ``train/alpha`` (alpha at each checkpoint; NaN for methods without one),
``train/ref_task_return`` (the task return of the episodes the reference policy finished) and
``train/ref_share`` (the share of environment steps the reference collected),
``train/constraint_active`` (the share of the updates since the last checkpoint whose estimate of
J(pi) - J(reference), the one alpha steps on, was negative: HEPO's half gap, EIPO's mean g in max-stage
iterations; NaN where there was none, as for methods without a constraint). ``train/task_return``
counts only the episodes pi finished, the official ``hepo_metric``. The evaluations and the test
protocols play pi, the policy a method delivers.
"""

from __future__ import annotations

from typing import Literal, NamedTuple

import jax
import jax.numpy as jnp
import optax

from heurl.algos import ppo
from heurl.algos.normalization import return_stats, scaled_rewards
from heurl.algos.ppo import (PPOConfig, agent_of, clipped_surrogate_loss, gae_advantages, next_state_values,
                             seen, value_loss)
from heurl.algos.ppo_parts import (Block, accumulated, annealed_adam, block_averages, empty_block,
                                   empty_recent_path, episode_task_returns, first_obs_stats, prepared,
                                   prepared_step, updated_recent_path)
from heurl.algos.skeleton import (Policy, Schedule, Setup, evaluation_outputs, path_position, run_outputs,
                                  test_records, train_and_evaluate)
from heurl.envs.core import Environment, step_autoreset
from heurl.envs.one_hot import with_vector_observations
from heurl.errors import ConfigError
from heurl.heuristics import HeuristicParams, corrupt
from heurl.heuristics.corruption import corruption_draws
from heurl.hyperparameters import hyperparameters, param

Method = Literal["j_only", "h_only", "j_plus_h", "pbrs", "hurl", "eipo", "hepo", "hepo_pbrs"]
TWO_POLICIES = ("eipo", "hepo", "hepo_pbrs")
WITH_ALPHA = TWO_POLICIES
MAX_STAGE, MIN_STAGE = 1, 0  # EIPO: the policy that collects (1: the reference pi_E, 0: pi)


@hyperparameters
class HEPOConfig(PPOConfig):
    method: Method = param("hepo", doc="what the policies learn from; see the module's table")
    heuristic_weight: float = param(1.0, within=(0.0, None), doc="lambda of j_plus_h: A_J + lambda A_H")
    separate_critics: bool = param(
        False, doc="a critic MLP per value (the HEPO code's separate); False: both values are heads of "
                   "one critic")
    alpha_form: Literal["paper", "official_v2"] = param(
        "paper", doc="paper: (1 + alpha) A_J + A_H; official_v2: alpha A_J + A_H (both alpha >= 0)")
    alpha_init: float | None = param(None, within=(0.0, None), doc="None: 0 for HEPO, 0.5 for EIPO")
    alpha_lr: float = param(0.01, within=(0.0, None), doc="step size of alpha's projected gradient step")
    alpha_grad_clip: float = param(1.0, within=(0.0, None), doc="clip of alpha's gradient estimate")
    eipo_alpha_update: Literal["every_minibatch", "stage_end"] = param(
        "every_minibatch", doc="when EIPO's alpha steps: every_minibatch, at each minibatch of the last epoch "
                               "of every max-stage iteration (rlpyt's use_adapt_alpha); stage_end, once as a "
                               "max stage ends (cleanrl's)")
    eipo_alpha_advantage: Literal["raw", "normalized"] = param(
        "raw", doc="what EIPO's alpha estimate weighs: raw, pi_E's GAE task advantage (rlpyt's "
                   "advantage_pi_prime); normalized, the batch-normalized one")
    eipo_alpha_sign: Literal["rlpyt", "descent"] = param(
        "rlpyt", doc="rlpyt: alpha - lr clip(loss), loss = -E[rho A_E], so alpha rises while pi leads pi_E; "
                     "descent: alpha - lr clip(E[rho A_E]), descent on the Lagrangian")
    eipo_alpha_lr: float = param(0.005, within=(0.0, None), doc="EIPO's alpha step size (rlpyt's alpha_lr)")
    eipo_alpha_clip: float = param(
        0.05, within=(0.0, None), doc="clip of EIPO's alpha gradient (rlpyt's alpha_clip=g-0.05,0.05)")
    eipo_alpha_floor: float | None = param(
        None, doc="lower bound of EIPO's alpha (None: unbounded, as rlpyt's; 0: alpha >= 0)")
    hurl_lambda: float = param(0.9, within=(0.0, 1.0), doc="HuRL's lambda at the start of training")
    hurl_schedule: Literal["constant", "linear", "tanh"] = param("tanh", doc="how HuRL's lambda rises to 1")
    hurl_horizon: float = param(0.5, within=(0.0, 1.0), doc="share of the iterations after which lambda is 1")
    hurl_h_scale: Literal["return_range"] | float = param(
        "return_range", within=(0.0, None),
        doc="HuRL's h from the potential: return_range maps its range onto the task's return range; "
            "a number c: h = c Phi")

    def check(self) -> None:
        super().check()
        if self.method in ("hepo", "hepo_pbrs") and self.num_envs % 2:
            raise ConfigError("num_envs",
                              f"{self.method} splits the environments in halves, {self.num_envs} is odd",
                              "use an even number of environments")
        if self.hurl_horizon <= 0.0:
            raise ConfigError("hurl_horizon", "must be positive",
                              "e.g. 0.5: lambda reaches 1 at half the run")

    @property
    def num_policies(self) -> int:
        return 2 if self.method in TWO_POLICIES else 1

    @property
    def initial_alpha(self) -> float:
        if self.alpha_init is not None:
            return self.alpha_init
        return 0.5 if self.method == "eipo" else 0.0


def hurl_lambda(config: HEPOConfig, i) -> jax.Array:
    """HuRL's lambda at iteration ``i`` (0-based): the official schedulers, reaching 1 after N iterations."""
    n = jnp.maximum(config.hurl_horizon * config.num_iterations, 1.0)
    progress = jnp.minimum(1.0, i / n)
    if config.hurl_schedule == "constant":
        return jnp.asarray(config.hurl_lambda, jnp.float32)
    if config.hurl_schedule == "linear":
        return config.hurl_lambda + (1.0 - config.hurl_lambda) * progress
    rise = jnp.minimum(1.0, jnp.tanh(progress * jnp.arctanh(0.99)) / 0.99)  # 1 at progress = 1
    return config.hurl_lambda + (1.0 - config.hurl_lambda) * rise


def pbrs_term(h, previous_h, terminated, gamma) -> jax.Array:
    """The HEPO code's PBRS port: F_t = gamma Phi(s_{t+1}) - Phi(s_t), with Phi(s_{t+1}) = h_t (0 at
    termination) and Phi(s_t) = h_{t-1}; for heuristics that are no potential."""
    return gamma * h * (1.0 - terminated) - previous_h


def hurl_reward(r, h, terminated, gamma, lam) -> jax.Array:
    """HuRL's reshaped reward r + (1 - lambda) gamma h(s'), with h(s') = 0 at termination."""
    return r + (1.0 - lam) * gamma * h * (1.0 - terminated)


def hurl_value_map(h_scale, potential_range, return_range) -> tuple[float, float]:
    """``(a, b)`` of HuRL's value-like h = a Phi + b: ``h_scale`` ``"return_range"`` maps ``potential_range``
    (lowest, highest Phi) linearly onto ``return_range`` (lowest, highest episode return); a number c is
    h = c Phi. Fails where the rule needs a range the heuristic or the environment does not give."""
    if h_scale != "return_range":
        return float(h_scale), 0.0
    missing = [what for what, known in (("the heuristic's potential", potential_range),
                                        ("the environment's return", return_range)) if known is None]
    if missing:
        raise ConfigError("hurl_h_scale", f"return_range needs a known range of {' and '.join(missing)}",
                          "give h's scale as a number instead, e.g. hurl_h_scale: 1.0")
    (phi_low, phi_high), (low, high) = potential_range, return_range
    if not phi_high > phi_low:
        raise ConfigError("hurl_h_scale", f"the potential is constant ({phi_low}), it has no range to map",
                          "give h's scale as a number instead, e.g. hurl_h_scale: 1.0")
    slope = (high - low) / (phi_high - phi_low)
    return slope, low - slope * phi_low


def potential_guidance(method: str, potential, state, next_state, terminated, gamma,
                       value_map=(1.0, 0.0)) -> jax.Array:
    """What PBRS and HuRL receive from the task's potential Phi for one transition (unscaled): PBRS's
    F = gamma Phi(s') - Phi(s) with Phi = 0 where the step terminated; HuRL's value-like h(s') = a Phi(s')
    + b (``value_map``: ``hurl_value_map``'s (a, b)), 0 where the step terminated."""
    if method == "hurl":
        slope, offset = value_map
        return jnp.where(terminated, 0.0, slope * potential(next_state) + offset)
    phi_next = jnp.where(terminated, 0.0, potential(next_state))
    return gamma * phi_next - potential(state)


def reward_streams(method: str, r, h, previous_h, terminated, gamma, lam, guidance=None) -> jax.Array:
    """The two rewards each policy's two critics learn, stacked on the last axis. ``guidance``: the
    scaled, received ``potential_guidance`` where the heuristic is a potential (None: the ports on h).

    A single policy's stream of weight 0 is zeroed: its critic's gradient would otherwise still reach
    the actor's step through the global gradient-norm clip (so h_only's policy would feel r)."""
    zero = jnp.zeros_like(r)
    shaping = pbrs_term(h, previous_h, terminated, gamma) if guidance is None else guidance
    if method in ("j_only", "pbrs", "hurl"):
        task = {"j_only": r, "pbrs": r + shaping,
                "hurl": hurl_reward(r, h if guidance is None else guidance, terminated, gamma, lam)}[method]
        return jnp.stack([task, zero], -1)
    if method == "h_only":
        return jnp.stack([zero, h], -1)
    if method == "hepo_pbrs":
        return jnp.stack([r, r + shaping], -1)
    return jnp.stack([r, h], -1)


def eipo_advantages(stage, alpha, advantages, rewards, normalize: bool) -> tuple[jax.Array, jax.Array]:
    """EIPO's stage objectives: ``(per-sample advantages, the stage's mean raw U)``.

    ``advantages`` ``[policies, steps, envs, 2]``: raw GAE of each policy (0: pi, 1: pi_E) and stream
    (0: task E, 1: heuristic I); ``rewards`` ``[steps, envs, 2]``: the streams' rewards. The advantages
    come back ``[steps, envs, 2]``: column 0 is what pi_E learns from, column 1 what pi learns from.
    Max stage: (A_E^{pi_E}, U_max = r_E + r_I + alpha A_E^{pi_E}); min stage: (U_min = (1 + alpha)
    A_E^{pi} + A_I^{pi} - (r_E + r_I), pi's own ((1 + alpha) A_E^{pi} + A_I^{pi}) / (2 + alpha) of its
    normalized streams)."""
    norm = (lambda x: batch_normalized(x[..., None])[..., 0]) if normalize else (lambda x: x)  # noqa: E731
    streams = jax.vmap(batch_normalized)(advantages) if normalize else advantages
    reward = rewards.sum(-1)
    task_e = advantages[1, ..., 0]
    u_max = reward + alpha * task_e
    u_min = (1.0 + alpha) * advantages[0, ..., 0] + advantages[0, ..., 1] - reward
    own = ((1.0 + alpha) * streams[0, ..., 0] + streams[0, ..., 1]) / (2.0 + alpha)
    maximizing = stage == MAX_STAGE
    columns = jnp.where(maximizing, jnp.stack([norm(task_e), norm(u_max)], -1),
                        jnp.stack([norm(u_min), own], -1))
    return columns, jnp.where(maximizing, u_max.mean(), u_min.mean())


def eipo_switch(stage, stage_score, objective) -> tuple[jax.Array, jax.Array, jax.Array]:
    """EIPO after an iteration: ``(stage, its score, whether a max stage ended)``. The stage flips where its
    ``objective`` (the mean raw U) fell below ``stage_score``, the stage's previous iteration's (-inf: none
    yet)."""
    switch = objective < stage_score
    return (jnp.where(switch, 1 - stage, stage), jnp.where(switch, -jnp.inf, objective),
            switch & (stage == MAX_STAGE))


def eipo_alpha_step(alpha, estimate, lr, clip, sign: str, floor: float | None) -> jax.Array:
    """EIPO's plain step of alpha on ``estimate``, an estimate of J(pi) - J(pi_E) (minus rlpyt's alpha_loss).

    rlpyt's step is alpha - lr clip(alpha_loss) = alpha + lr clip(estimate): alpha rises while pi leads pi_E,
    the opposite of descent on the Lagrangian, whose alpha-gradient is J(pi) - J(pi_E) (``sign="descent"``).
    rlpyt's alpha has no bounds; ``floor`` keeps it at or above a value."""
    step = lr * jnp.clip(estimate, -clip, clip)
    alpha = alpha + step if sign == "rlpyt" else alpha - step
    return alpha if floor is None else jnp.maximum(floor, alpha)


def eipo_alpha_estimate(ratio, task_advantages, clip_coef) -> jax.Array:
    """rlpyt's estimate of J(pi) - J(pi_E) on pi_E's samples: PPO's clipped surrogate of pi against pi_E,
    E[min(rho A_E, clip(rho, 1 +- eps) A_E)], rho = pi(a) / pi_E(a) (minus its policy loss, alpha_loss)."""
    return -clipped_surrogate_loss(ratio, task_advantages, clip_coef)


def stream_weights(config: HEPOConfig, alpha) -> jax.Array:
    """``[policies, 2]``: how much each policy weighs the normalized advantages of the two streams."""
    method = config.method
    one, zero = jnp.float32(1.0), jnp.float32(0.0)
    if method in ("j_only", "pbrs", "hurl"):
        return jnp.stack([jnp.stack([one, zero])])
    if method == "h_only":
        return jnp.stack([jnp.stack([zero, one])])
    if method == "j_plus_h":
        return jnp.stack([jnp.stack([one, jnp.float32(config.heuristic_weight)])])
    if method == "eipo":  # each policy's stage advantage is a column of its own (``eipo_advantages``)
        return jnp.stack([jnp.stack([zero, one]), jnp.stack([one, zero])])
    task_weight = 1.0 + alpha if config.alpha_form == "paper" else alpha
    return jnp.stack([jnp.stack([task_weight, one]), jnp.stack([zero, one])])


def mixed_advantages(weights, advantages) -> jax.Array:
    """Convex combination of the streams' advantages (last axis) with ``weights`` (2,)."""
    return (advantages @ weights) / jnp.sum(weights)


def adam_alpha_step(alpha, opt_state, gradient, lr, grad_clip) -> tuple[jax.Array, optax.OptState]:
    """The HEPO code's step: Adam on the clipped gradient J(pi) - J(reference), then alpha >= 0.

    Adam moves alpha by about ``lr`` per step whatever the gradient's scale, so alpha follows the sign
    of the gap rather than its size; a plain step of a half-gap of normalized advantages (~0.05)
    would leave alpha near 0 for hundreds of iterations."""
    updates, opt_state = optax.adam(lr).update(jnp.clip(gradient, -grad_clip, grad_clip), opt_state)
    return jnp.maximum(0.0, alpha + updates), opt_state


def half_gap(task_advantages, behaviour) -> jax.Array:
    """HEPO's estimate of J(pi) - J(pi_H): ``task_advantages`` ``[policies, steps, envs]``, batch-normalized
    with each policy's critics; the mean over pi's environments minus that over pi_H's, averaged."""
    own = (behaviour == 0).astype(jnp.float32)
    mean_over = lambda mask: jnp.sum(task_advantages * mask, axis=(1, 2)) / (  # noqa: E731
        mask.sum() * task_advantages.shape[1])
    return jnp.mean(mean_over(own) - mean_over(1.0 - own))


def no_constraint_checks() -> tuple[jax.Array, jax.Array]:
    return jnp.int32(0), jnp.int32(0)


def constraint_active(checks, active) -> jax.Array:
    """The share of the ``checks`` updates whose estimate said J(pi) < J(reference); NaN where none."""
    return jnp.where(checks > 0, active / jnp.maximum(checks, 1).astype(jnp.float32), jnp.nan)


def behaviours_part(x, behaviour) -> jax.Array:
    """From ``x`` ``[policies, steps, envs, ...]``, each environment's entries of its behaviour policy."""
    return jnp.moveaxis(x, 0, 2)[:, jnp.arange(x.shape[2]), behaviour]


def batch_normalized(advantages) -> jax.Array:
    """Normalize over steps and environments (axes 0, 1) for each stream (the last axis); torch's std."""
    flat = advantages.reshape(-1, advantages.shape[-1])
    return (advantages - flat.mean(0)) / (flat.std(0, ddof=1) + 1e-8)


# --- Acting: pi, the policy a method delivers --------------------------------------------------------

def act(policy: Policy, obs, key: jax.Array, deterministic) -> jax.Array:
    """pi's action, as PPO's (``ppo.act``) with both critics in its network."""
    return ppo.act(policy, obs, key, deterministic, critics=2)


def value(policy: Policy, obs) -> jax.Array:
    """pi's stream-0 critic: the task reward's value for hepo, hepo_pbrs, eipo, j_plus_h and j_only (the
    learned reference of "right" the heuristic assessment compares with); the shaped task stream's for
    pbrs and hurl, and zero's for h_only (its stream 0 has no reward)."""
    agent, _ = agent_of(policy.config, policy.env, critics=2)
    return agent.apply(policy.params["agent"], seen(policy, obs))[2][..., 0]


# --- Training ----------------------------------------------------------------------------------------

class Transition(NamedTuple):
    obs: jax.Array  # as the policies saw it (normalized)
    action: jax.Array  # the executed (behaviour's) action, before clipping to the action space
    log_prob: jax.Array  # the behaviour policy's log-probability of it
    values: jax.Array  # [policies, envs, 2]: each policy's two critics
    task_reward: jax.Array
    received_heuristic: jax.Array  # the corrupted term F', unscaled
    received_guidance: jax.Array  # PBRS / HuRL on a potential: the corrupted potential_guidance, unscaled
    true_heuristic: jax.Array
    flipped: jax.Array
    terminated: jax.Array
    done: jax.Array
    final_values: jax.Array  # [policies, envs, 2]: values of the true next observation


class Runner(NamedTuple):
    agents: dict  # [policies, ...]
    opt_states: optax.OptState  # [policies, ...]
    env_state: object
    obs: object
    obs_stats: object
    return_stats: tuple  # one per stream
    episode_task_return: jax.Array  # [envs]
    recent_path: jax.Array | None  # [max_episode_steps, 2]: env 0's latest positions (pi's, EIPO's collector's)
    previous_h: jax.Array  # [envs]: the heuristic reward of the step that reached the current state
    alpha: jax.Array
    alpha_opt: optax.OptState  # HEPO: Adam's state for alpha
    stage: jax.Array  # EIPO: which policy collects; else unused
    stage_score: jax.Array  # EIPO: the stage objective's mean raw U in the stage's previous iteration
    block: Block  # finished_return, episodes and steps: [policies]
    constraint: tuple  # since the last evaluation: (updates with an estimate of J(pi) - J(reference), those < 0)


def train(config: HEPOConfig, env: Environment, heuristic, heuristic_params: HeuristicParams,
          key: jax.Array, progress=None) -> dict[str, jax.Array]:
    """Train pi (and its reference) in the run skeleton; return pi's evaluation, training and test records
    as arrays."""
    num_envs, num_steps, policies = config.num_envs, config.num_steps, config.num_policies
    method = config.method
    task_env, env = env, with_vector_observations(env)
    agent, distribution = agent_of(config, env, critics=2)
    init_key, reset_key, rollout_key, corruption_key, shuffle_key, eval_key, test_key = jax.random.split(
        key, 7)

    # PBRS and HuRL read a potential heuristic's Phi; the others, and other heuristics, its term
    potential = getattr(heuristic, "potential", None) if method in ("pbrs", "hepo_pbrs", "hurl") else None
    value_map = (hurl_value_map(config.hurl_h_scale, getattr(heuristic, "potential_range", None),
                                getattr(task_env, "return_range", None))
                 if method == "hurl" and potential is not None else (1.0, 0.0))
    apply_all = jax.vmap(agent.apply, in_axes=(0, None))  # every policy on the same observations
    # EIPO's alpha step with the config's settings; the estimate it steps on depends on eipo_alpha_update
    alpha_step = lambda alpha, estimate: eipo_alpha_step(  # noqa: E731
        alpha, estimate, config.eipo_alpha_lr, config.eipo_alpha_clip, config.eipo_alpha_sign,
        config.eipo_alpha_floor)
    env_index = jnp.arange(num_envs)

    def behaviour_of(stage) -> jax.Array:
        """Which policy drives each environment this iteration."""
        if method in ("hepo", "hepo_pbrs"):
            return (jnp.arange(num_envs) >= num_envs // 2).astype(jnp.int32)
        if method == "eipo":
            return jnp.full(num_envs, stage, jnp.int32)
        return jnp.zeros(num_envs, jnp.int32)

    raw_obs, env_state = jax.vmap(env.reset)(jax.random.split(reset_key, num_envs))
    position = path_position(env_state)
    obs_stats = first_obs_stats(raw_obs)
    one_obs = jax.tree.map(lambda x: x[0], prepared(config, obs_stats, raw_obs))
    agent_params = jax.vmap(agent.init, in_axes=(0, None))(jax.random.split(init_key, policies), one_obs)
    optimizer = annealed_adam(config)

    def env_step(carry, xs):
        agents, env_state, obs, obs_stats, episode_task_return, behaviour = carry
        step_key, draws = xs
        action_key, env_key = jax.random.split(step_key)
        heads, log_stds, values = apply_all(agents, obs)  # [policies, envs, ...]
        actions = jax.vmap(distribution.sample)(jax.random.split(action_key, policies), heads, log_stds)
        action = actions[behaviour, env_index]
        log_probs = jax.vmap(distribution.log_prob, in_axes=(0, 0, None))(heads, log_stds, action)
        out = jax.vmap(lambda k, s, a: step_autoreset(env, k, s, a))(
            jax.random.split(env_key, num_envs), env_state, distribution.executed(action))
        true_term = jax.vmap(heuristic.term, (None, 0, 0, 0))(heuristic_params, env_state, out.next_state,
                                                              out.terminated)
        received, flipped = jax.vmap(corrupt, (0, 0, None))(draws, true_term, heuristic_params)
        guidance = received
        if potential is not None:
            guidance = jax.vmap(corrupt, (0, 0, None))(draws, jax.vmap(
                lambda s, s2, t: potential_guidance(method, potential, s, s2, t, config.gamma, value_map))(
                    env_state, out.next_state, out.terminated), heuristic_params)[0]
        done = out.terminated | out.truncated
        obs_stats, final_obs, next_obs = prepared_step(config, obs_stats, out, done)
        final_values = apply_all(agents, final_obs)[2]
        episode_task_return = episode_task_return + out.reward
        transition = Transition(obs, action, log_probs[behaviour, env_index], values, out.reward, received,
                                guidance, true_term, flipped, out.terminated, done, final_values)
        carry = (agents, out.state, next_obs, obs_stats, jnp.where(done, 0.0, episode_task_return), behaviour)
        trace = (transition, jnp.where(done, episode_task_return, 0.0),
                 None if position is None else position(out.next_state)[0])
        return carry, trace

    def ppo_loss(agent_params, batch, weights):
        """One policy's loss on samples of either behaviour policy: the ratio is to the behaviour's
        log-probability and the advantage is the behaviour's critics', mixed with this policy's weights."""
        obs, action, behaviour_log_prob, stream_advantages, old_values, returns = batch
        head, log_std, values = agent.apply(agent_params, obs)
        log_ratio = distribution.log_prob(head, log_std, action) - behaviour_log_prob
        ratio = jnp.exp(log_ratio)
        pg_loss = clipped_surrogate_loss(ratio, mixed_advantages(weights, stream_advantages),
                                         config.clip_coef)
        clip = config.clip_coef if config.clip_vloss else None
        v_loss = value_loss(values[:, 0], old_values[:, 0], returns[:, 0], clip) + value_loss(
            values[:, 1], old_values[:, 1], returns[:, 1], clip)
        entropy = distribution.entropy(head, log_std)
        loss = pg_loss - config.ent_coef * entropy + config.vf_coef * v_loss
        return loss, dict(policy_loss=pg_loss, value_loss=v_loss, entropy=entropy,
                          approx_kl=jnp.mean((ratio - 1.0) - log_ratio),
                          clipfrac=jnp.mean(jnp.abs(ratio - 1.0) > config.clip_coef))

    def one_policy_update(agent_params, opt_state, batch, weights):
        grads, losses = jax.grad(ppo_loss, has_aux=True)(agent_params, batch, weights)
        updates, opt_state = optimizer.update(grads, opt_state, agent_params)
        return optax.apply_updates(agent_params, updates), opt_state, losses

    def minibatch_update(carry, batch, weights):
        agents, opt_states = carry
        shared, own = batch[:4], batch[4:]  # samples are shared; values and returns are each policy's
        agents, opt_states, losses = jax.vmap(
            lambda p, o, own_part, w: one_policy_update(p, o, (*shared, *own_part), w))(
                agents, opt_states, own, weights)
        return (agents, opt_states), losses

    def shuffled(epoch_key, batch):
        """``(order, minibatches)``: the epoch's sample order, ``[minibatches, size]``, and the batch in it."""
        order = jax.random.permutation(epoch_key, config.batch_size).reshape(config.num_minibatches, -1)
        shared, own = batch[:4], batch[4:]
        minibatches = (*jax.tree.map(lambda x: x[order], shared), *jax.tree.map(lambda x: x[:, order], own))
        # scan wants the minibatch axis first: move the policies' axis of the per-policy parts behind it
        minibatches = (*minibatches[:4], *jax.tree.map(lambda x: jnp.moveaxis(x, 0, 1), minibatches[4:]))
        return order, minibatches

    def epoch(carry, epoch_key, batch, weights):
        return jax.lax.scan(lambda c, b: minibatch_update(c, b, weights), carry, shuffled(epoch_key, batch)[1])

    def eipo_epoch_with_alpha(carry, epoch_key, batch, weights, task_advantages, alpha, steps):
        """An epoch in which, as in rlpyt's last epoch, alpha steps (where ``steps``) before each minibatch's
        update, on that minibatch's estimate with pi's parameters of the moment; also the estimates."""
        order, minibatches = shuffled(epoch_key, batch)

        def update(carry, xs):
            agents, opt_states, alpha = carry
            minibatch, task_advantage = xs
            head, log_std, _ = agent.apply(pi_of(agents), minibatch[0])
            ratio = jnp.exp(distribution.log_prob(head, log_std, minibatch[1]) - minibatch[2])
            estimate = eipo_alpha_estimate(ratio, task_advantage, config.clip_coef)
            alpha = jnp.where(steps, alpha_step(alpha, estimate), alpha)
            (agents, opt_states), losses = minibatch_update((agents, opt_states), minibatch, weights)
            return (agents, opt_states, alpha), (losses, estimate)

        (agents, opt_states, alpha), (losses, estimates) = jax.lax.scan(
            update, (*carry, alpha), (minibatches, task_advantages[order]))
        return (agents, opt_states), alpha, losses, estimates

    def iteration(runner: Runner, i):
        behaviour = behaviour_of(runner.stage)
        step_keys = jax.random.split(jax.random.fold_in(rollout_key, i), num_steps)
        draws = corruption_draws(jax.random.fold_in(corruption_key, i), (num_steps, num_envs))
        (_, env_state, obs, obs_stats, episode_task_return, _), (rollout, finished_return, path) = \
            jax.lax.scan(env_step, (runner.agents, runner.env_state, runner.obs, runner.obs_stats,
                                    runner.episode_task_return, behaviour), (step_keys, draws))

        # the two reward streams, each normalized on its own
        h = heuristic_params.scale * rollout.received_heuristic
        previous_h = jnp.concatenate([runner.previous_h[None], jnp.where(rollout.done[:-1], 0.0, h[:-1])])
        terminated = rollout.terminated.astype(jnp.float32)
        lam = hurl_lambda(config, i) if method == "hurl" else jnp.float32(1.0)
        discount = lam * config.gamma  # HuRL discounts with lambda gamma; every other method with gamma
        guidance = None if potential is None else heuristic_params.scale * rollout.received_guidance
        raw_streams = reward_streams(method, rollout.task_reward, h, previous_h, terminated, config.gamma,
                                     lam, guidance)
        streams, ret_stats = raw_streams, runner.return_stats
        if config.norm_reward:
            scaled = [scaled_rewards(ret_stats[k], raw_streams[..., k], rollout.terminated, discount)
                      for k in range(2)]
            ret_stats = tuple(s for s, _ in scaled)
            streams = jnp.clip(jnp.stack([x for _, x in scaled], -1), -config.clip_reward, config.clip_reward)

        # GAE for every (policy, stream) with that policy's critic: [policies, steps, envs, 2]
        values = jnp.moveaxis(rollout.values, 1, 0)
        final_values = jnp.moveaxis(rollout.final_values, 1, 0)
        last_values = apply_all(runner.agents, obs)[2]
        episode_end = rollout.terminated if config.bootstrap_truncated else rollout.done

        def advantages_of(values, last_value, final_values, rewards):
            next_values = next_state_values(values, last_value, final_values, rollout.done)
            return gae_advantages(rewards, values, next_values, episode_end.astype(jnp.float32), rollout.done,
                                  discount, config.gae_lambda)

        per_stream = jax.vmap(advantages_of, in_axes=(-1, -1, -1, -1), out_axes=-1)
        advantages = jax.vmap(per_stream, in_axes=(0, 0, 0, None))(values, last_values, final_values, streams)
        returns = advantages + values
        normalized_advantages = jax.vmap(batch_normalized)(advantages) if config.norm_adv else advantages
        # every sample carries its behaviour policy's advantages
        behaviour_advantages = behaviours_part(normalized_advantages, behaviour)
        if method == "eipo":
            behaviour_advantages, stage_objective = eipo_advantages(runner.stage, runner.alpha, advantages,
                                                                    streams, config.norm_adv)

        weights = stream_weights(config, runner.alpha)
        flat = lambda x: x.reshape(config.batch_size, *x.shape[2:])  # noqa: E731
        per_policy = lambda x: x.reshape(policies, config.batch_size, *x.shape[3:])  # noqa: E731
        batch = (jax.tree.map(flat, rollout.obs),
                 flat(rollout.action), flat(rollout.log_prob), flat(behaviour_advantages),
                 per_policy(values), per_policy(returns))
        epoch_keys = jax.random.split(jax.random.fold_in(shuffle_key, i), config.update_epochs)
        alpha, alpha_opt, stage, stage_score = (runner.alpha, runner.alpha_opt, runner.stage,
                                                runner.stage_score)
        alpha_every_minibatch = method == "eipo" and config.eipo_alpha_update == "every_minibatch"
        (agents, opt_states), losses = jax.lax.scan(
            lambda c, k: epoch(c, k, batch, weights), (runner.agents, runner.opt_states),
            epoch_keys[:-1] if alpha_every_minibatch else epoch_keys)

        # the constraint's estimate of J(pi) - J(reference) at this update (NaN: none)
        estimate = jnp.float32(jnp.nan)
        if method in ("hepo", "hepo_pbrs"):
            estimate = half_gap(normalized_advantages[..., 0], behaviour)
            alpha, alpha_opt = adam_alpha_step(alpha, alpha_opt, estimate, config.alpha_lr, config.alpha_grad_clip)
        elif method == "eipo":
            maximizing = stage == MAX_STAGE  # only pi_E's samples give the estimate
            task_advantages = (batch[3][:, 0] if config.eipo_alpha_advantage == "normalized"
                               else flat(advantages[1, ..., 0]))
            if alpha_every_minibatch:
                (agents, opt_states), alpha, last_losses, estimates = eipo_epoch_with_alpha(
                    (agents, opt_states), epoch_keys[-1], batch, weights, task_advantages, alpha, maximizing)
                losses = jax.tree.map(lambda x, y: jnp.concatenate([x, y[None]]), losses, last_losses)
                estimate = estimates.mean()
                stage, stage_score, _ = eipo_switch(stage, stage_score, stage_objective)
            else:
                head, log_std, _ = agent.apply(pi_of(agents), batch[0])
                ratio = jnp.exp(distribution.log_prob(head, log_std, batch[1]) - batch[2])
                estimate = jnp.mean(ratio * task_advantages)
                stage, stage_score, max_stage_ended = eipo_switch(stage, stage_score, stage_objective)
                alpha = jnp.where(max_stage_ended, alpha_step(alpha, estimate), alpha)
            estimate = jnp.where(maximizing, estimate, jnp.nan)
        checked = jnp.isfinite(estimate)
        constraint = (runner.constraint[0] + checked, runner.constraint[1] + (checked & (estimate < 0)))

        ended = rollout.done
        by_policy = jax.nn.one_hot(behaviour, policies, dtype=jnp.float32).T  # [policies, envs]
        block = accumulated(runner.block, (finished_return.sum(0) * by_policy).sum(-1),
                            (ended.sum(0) * by_policy).sum(-1).astype(jnp.int32),
                            (num_steps * by_policy).sum(-1).astype(jnp.int32), rollout.task_reward + h,
                            rollout, {k: v[:, :, 0] for k, v in losses.items()})  # records follow pi
        previous_h_end = jnp.where(rollout.done[-1], 0.0, h[-1])
        runner = Runner(agents, opt_states, env_state, obs, obs_stats, ret_stats, episode_task_return,
                        updated_recent_path(runner.recent_path, path), previous_h_end, alpha, alpha_opt,
                        stage, stage_score, block, constraint)
        return runner, None

    def pi_of(agents):
        return jax.tree.map(lambda x: x[0], agents)

    def at_evaluation(runner: Runner) -> tuple[dict, Runner]:
        """The training records since the last evaluation; the runner with its sums restarted."""
        entries = {**block_records(runner.block, runner.alpha),
                   "train/constraint_active": constraint_active(*runner.constraint)}
        if position is not None:
            entries["train/path"] = runner.recent_path
        return entries, runner._replace(block=empty_block((policies,)), constraint=no_constraint_checks())

    def policy_of(runner: Runner) -> dict:
        return {"agent": pi_of(runner.agents), "obs_stats": runner.obs_stats}

    def block_records(block: Block, alpha) -> dict:
        returns = episode_task_returns(block)
        return {
            "train/task_return": returns[0],
            "train/ref_task_return": returns[1] if policies > 1 else jnp.float32(jnp.nan),
            "train/ref_share": block.steps[1:].sum() / block.steps.sum().astype(jnp.float32),
            "train/alpha": alpha if method in WITH_ALPHA else jnp.float32(jnp.nan),
            **block_averages(block),
        }

    first_obs = prepared(config, obs_stats, raw_obs)
    runner = Runner(agent_params, jax.vmap(optimizer.init)(agent_params), env_state, first_obs, obs_stats,
                    (return_stats(num_envs), return_stats(num_envs)), jnp.zeros(num_envs, jnp.float32),
                    empty_recent_path(position, env.max_episode_steps), jnp.zeros(num_envs, jnp.float32),
                    jnp.float32(config.initial_alpha),
                    optax.adam(config.alpha_lr).init(jnp.float32(config.initial_alpha)), jnp.int32(MAX_STAGE),
                    jnp.float32(-jnp.inf), empty_block((policies,)), no_constraint_checks())
    setup = Setup(config, task_env, heuristic, heuristic_params, act, position=position,
                  path_dtype=jnp.float16)
    schedule = Schedule(config.num_iterations, config.batch_size, config.eval_every)
    runner, best, _, evaluations = train_and_evaluate(setup, schedule, iteration, policy_of, runner, eval_key,
                                                      progress, at_evaluation)
    return {**evaluation_outputs(schedule, evaluations),
            **test_records(setup, best, test_key, config.test_episodes),
            **run_outputs(policy_of(runner), config.num_iterations * config.batch_size, best, eval_key)}
