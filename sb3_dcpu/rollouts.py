"""Branched model rollouts (MBPO style) and the preallocated buffers that hold them."""

from collections.abc import Callable
from typing import NamedTuple

import torch as th
from stable_baselines3.common.type_aliases import ReplayBufferSamples
from stable_baselines3.sac.policies import Actor

from sb3_dcpu.distributions import gaussian_log_prob
from sb3_dcpu.dynamics.ensemble import DynamicsEnsemble
from sb3_dcpu.dynamics.reward import RewardFn
from sb3_dcpu.dynamics.termination import TerminationFn

RolloutLength = int | tuple[int, int, int, int]


class ModelBuffer:
    """
    A ring buffer of model transitions, preallocated on the device, filled and sampled in batches.

    :param capacity: Maximum number of transitions kept (the oldest are overwritten).
    :param obs_dim: Observation size.
    :param action_dim: Action size.
    :param device: Torch device.
    """

    def __init__(self, capacity: int, obs_dim: int, action_dim: int, device: th.device) -> None:
        self.capacity = capacity
        self.observations = th.zeros(capacity, obs_dim, device=device)
        self.actions = th.zeros(capacity, action_dim, device=device)
        self.next_observations = th.zeros(capacity, obs_dim, device=device)
        self.rewards = th.zeros(capacity, 1, device=device)
        self.dones = th.zeros(capacity, 1, device=device)
        self.pos = 0
        self.size = 0

    def add(self, obs: th.Tensor, actions: th.Tensor, rewards: th.Tensor, next_obs: th.Tensor, dones: th.Tensor) -> None:
        n = obs.shape[0]
        if n > self.capacity:  # keep the newest transitions only
            obs, actions, rewards, next_obs, dones = (x[-self.capacity :] for x in (obs, actions, rewards, next_obs, dones))
            n = self.capacity
        idx = (self.pos + th.arange(n, device=obs.device)) % self.capacity
        self.observations[idx] = obs
        self.actions[idx] = actions
        self.rewards[idx] = rewards.reshape(-1, 1)
        self.next_observations[idx] = next_obs
        self.dones[idx] = dones.reshape(-1, 1).float()
        self.pos = (self.pos + n) % self.capacity
        self.size = min(self.size + n, self.capacity)

    def clear(self) -> None:
        """Forget every transition (the storage stays allocated)."""
        self.pos = 0
        self.size = 0

    def sample(self, batch_size: int) -> ReplayBufferSamples:
        if self.size == 0:
            raise RuntimeError("The model buffer is empty: generate model rollouts before sampling it.")
        idx = th.randint(self.size, (batch_size,), device=self.observations.device)
        return ReplayBufferSamples(
            self.observations[idx], self.actions[idx], self.next_observations[idx], self.dones[idx], self.rewards[idx]
        )


def concat_samples(real: ReplayBufferSamples, model: ReplayBufferSamples) -> ReplayBufferSamples:
    """One training batch from a real and a model part."""
    return ReplayBufferSamples(*(th.cat([r, m]) for r, m in zip(real[:5], model[:5], strict=True)))


def rollout_length_at(schedule: RolloutLength, num_timesteps: int) -> int:
    """
    The model rollout length after ``num_timesteps`` real steps.

    :param schedule: a fixed length, or MBPO's linear schedule
        ``(start_step, end_step, min_length, max_length)``: ``min_length`` until
        ``start_step``, then linearly to ``max_length`` at ``end_step``.
    """
    if isinstance(schedule, int):
        return schedule
    start, end, low, high = schedule
    fraction = min(max((num_timesteps - start) / max(end - start, 1), 0.0), 1.0)
    return int(round(low + fraction * (high - low)))


def max_rollout_length(schedule: RolloutLength) -> int:
    """The longest rollout ``schedule`` asks for (what a model buffer must make room for)."""
    return schedule if isinstance(schedule, int) else max(schedule[2:])


class ModelTransition(NamedTuple):
    next_obs: th.Tensor
    rewards: th.Tensor
    dones: th.Tensor
    finite: th.Tensor
    """False where the model predicted NaN/inf (those values are zeroed: discard them)."""
    disagreement: th.Tensor


class ModelStepper:
    """
    One model transition for a batch of states and (learner-scale) actions: the dynamics
    ensemble plus the known reward and termination functions, where given.

    :param dynamics: The fitted ensemble.
    :param mode: ``"mean"``, ``"ensemble"``, ``"member"`` or ``"optimistic"`` (see :meth:`DynamicsEnsemble.step`).
    :param member: The member for ``mode="member"``.
    :param reward_fn: Known reward ``(obs, env_action, next_obs) -> [n]``; else the learned one.
    :param termination_fn: Known termination ``(obs, env_action, next_obs) -> [n] bool``.
    :param unscale_action: Maps buffer-scale actions to env actions for the two functions.
    :param hallucination_dim: Trailing policy outputs that are hallucinated controls ``u``
        (``mode="optimistic"``); the model and the two functions see only the real action.
    :param beta: Confidence-set width of ``mode="optimistic"``.
    :param epistemic: ``mode="optimistic"``'s sigma: the members' spread (HUCRL) or, if
        ``False``, the moment-matched total std.
    """

    def __init__(
        self,
        dynamics: DynamicsEnsemble,
        mode: str = "ensemble",
        member: int | None = None,
        reward_fn: RewardFn | None = None,
        termination_fn: TerminationFn | None = None,
        unscale_action: Callable[[th.Tensor], th.Tensor] | None = None,
        hallucination_dim: int = 0,
        beta: float = 1.0,
        epistemic: bool = True,
    ) -> None:
        self.dynamics = dynamics
        self.mode = mode
        self.member = member
        self.reward_fn = reward_fn
        self.termination_fn = termination_fn
        self.unscale_action = unscale_action
        self.hallucination_dim = hallucination_dim
        self.beta = beta
        self.epistemic = epistemic
        self.nonfinite = 0  # predictions discarded for NaN/inf

    def draw_members(self, n: int) -> th.Tensor | None:
        """
        With ``mode="ensemble"``, one elite member for each of ``n`` trajectories (the paper's
        Algorithm 2: a trajectory is rolled out in one sampled model, so that values estimate
        ``E_f[V^f_pi]``, not the value of the mixture MDP); ``None`` in the other modes.
        """
        return self.dynamics.draw_members(n) if self.mode == "ensemble" else None

    def __call__(self, obs: th.Tensor, actions: th.Tensor, members: th.Tensor | None = None) -> ModelTransition:
        """
        :param obs: ``[n, obs_dim]`` states.
        :param actions: ``[n, action_dim (+ hallucination_dim)]`` learner-scale actions.
        :param members: With ``mode="ensemble"``, each row's member (:meth:`draw_members`);
            ``None`` draws a member per row for this step alone.
        """
        real_actions = actions[:, : actions.shape[1] - self.hallucination_dim]
        hallucination = actions[:, real_actions.shape[1] :] if self.hallucination_dim else None
        member = members if self.mode == "ensemble" else self.member
        step = self.dynamics.step(obs, real_actions, self.mode, member, hallucination, self.beta, self.epistemic)
        env_actions = real_actions if self.unscale_action is None else self.unscale_action(real_actions)
        rewards = step.reward if self.reward_fn is None else self.reward_fn(obs, env_actions, step.next_obs)
        assert rewards is not None, "The ensemble learns no reward, so a reward_fn is required."
        if self.termination_fn is None:
            dones = th.zeros(obs.shape[0], dtype=th.bool, device=obs.device)
        else:
            dones = self.termination_fn(obs, env_actions, step.next_obs)
        finite = th.isfinite(step.next_obs).all(dim=1) & th.isfinite(rewards)
        self.nonfinite += int((~finite).sum())
        next_obs, rewards = th.nan_to_num(step.next_obs), th.nan_to_num(rewards)
        return ModelTransition(next_obs, rewards, dones, finite, th.nan_to_num(step.disagreement))


class Rollouts(NamedTuple):
    """What a batch of branched rollouts visited."""

    states: th.Tensor
    """``[m, obs_dim]``: every state an action was taken in (the procedure's own states)."""
    disagreement: float
    """The mean width of the ensemble's confidence set along the rollouts (eq. 5)."""


@th.inference_mode()
def branched_rollouts(
    stepper: ModelStepper,
    policy: Callable[[th.Tensor], th.Tensor],
    start_obs: th.Tensor,
    length: int,
    buffer: ModelBuffer | None = None,
) -> Rollouts:
    """
    Roll the policy out in the model for ``length`` steps from every start state at once,
    adding every transition to ``buffer`` (off-policy learners). Rollouts stop where they
    terminate; with ``mode="ensemble"`` each keeps one elite member throughout.

    :param stepper: The model transition.
    :param policy: Maps observations to (sampled) actions in the replay buffer's scale.
    :param start_obs: ``[n, obs_dim]`` real states to branch from.
    :param length: Steps per rollout.
    :param buffer: Where transitions go (``None``: only the visited states are returned).
    """
    obs = start_obs
    members = stepper.draw_members(obs.shape[0])
    visited, disagreements = [], []
    for _ in range(length):
        if obs.shape[0] == 0:
            break
        actions = policy(obs)
        transition = stepper(obs, actions, members)
        keep = transition.finite
        if buffer is not None:
            buffer.add(obs[keep], actions[keep], transition.rewards[keep], transition.next_obs[keep], transition.dones[keep])
        visited.append(obs)
        disagreements.append(transition.disagreement)
        alive = keep & ~transition.dones
        obs = transition.next_obs[alive]
        members = None if members is None else members[alive]
    disagreement = float(th.stack(disagreements).mean()) if disagreements else 0.0
    return Rollouts(th.cat(visited) if visited else start_obs[:0], disagreement)


class Trajectories(NamedTuple):
    """Imagined on-policy trajectories, ``[horizon, n, ·]`` (on-policy learners)."""

    observations: th.Tensor
    gaussian_actions: th.Tensor
    """Pre-tanh actions (the executed ones are their tanh)."""
    log_probs: th.Tensor
    """Pre-tanh Gaussian log-densities of the acting policy."""
    rewards: th.Tensor
    dones: th.Tensor
    valid: th.Tensor
    """False for the steps after a rollout terminated."""
    last_observations: th.Tensor
    disagreement: float


@th.inference_mode()
def imagined_trajectories(stepper: ModelStepper, actor: Actor, start_obs: th.Tensor, length: int) -> Trajectories:
    """
    Sample ``length``-step trajectories of ``actor`` in the model from every start state at
    once, keeping the batch shape (terminated rollouts are masked, not dropped); with
    ``mode="ensemble"`` each trajectory keeps one elite member throughout.

    :param stepper: The model transition.
    :param actor: A tanh-squashed Gaussian actor.
    :param start_obs: ``[n, obs_dim]`` real states.
    :param length: Horizon.
    """
    obs = start_obs
    members = stepper.draw_members(obs.shape[0])
    valid = th.ones(obs.shape[0], dtype=th.bool, device=obs.device)
    columns: dict[str, list[th.Tensor]] = {key: [] for key in ("obs", "gaussian", "log_prob", "reward", "done", "valid")}
    disagreements = []
    for _ in range(length):
        mean, log_std, _ = actor.get_action_dist_params(obs)
        gaussian = mean + log_std.exp() * th.randn_like(mean)
        transition = stepper(obs, th.tanh(gaussian), members)
        for key, value in zip(
            columns,
            (
                obs,
                gaussian,
                gaussian_log_prob(mean, log_std, gaussian),
                transition.rewards,
                transition.dones,
                valid & transition.finite,  # a step whose prediction is NaN/inf carries no reward
            ),
            strict=True,
        ):
            columns[key].append(value)
        disagreements.append(transition.disagreement)
        valid = valid & transition.finite & ~transition.dones
        obs = transition.next_obs
    stacked = {key: th.stack(values) for key, values in columns.items()}
    return Trajectories(
        stacked["obs"],
        stacked["gaussian"],
        stacked["log_prob"],
        stacked["reward"],
        stacked["done"].float(),
        stacked["valid"],
        obs,
        float(th.stack(disagreements).mean()),
    )
