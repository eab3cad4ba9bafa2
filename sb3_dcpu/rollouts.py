"""Branched model rollouts (MBPO style) and the preallocated buffers that hold them."""

from collections.abc import Callable
from typing import NamedTuple

import torch as th
from stable_baselines3.common.type_aliases import ReplayBufferSamples
from stable_baselines3.sac.policies import Actor

from sb3_dcpu.distributions import gaussian_log_prob
from sb3_dcpu.dynamics.model_env import ModelEnv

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

    def resize(self, capacity: int) -> None:
        """
        Hold at most ``capacity`` transitions from now on, keeping the newest of those held: a
        buffer sized for a number of iterations of rollouts follows the rollout length's schedule
        (MBPO reallocates its model pool as the length grows).

        :param capacity: The new maximum number of transitions.
        """
        if capacity == self.capacity:
            return
        # Oldest to newest: the ring starts at pos once it has wrapped, at 0 before.
        order = (self.pos - self.size + th.arange(self.size, device=self.observations.device)) % self.capacity
        keep = order[max(self.size - capacity, 0) :]
        for name in ("observations", "actions", "next_observations", "rewards", "dones"):
            old = getattr(self, name)
            new = old.new_zeros(capacity, old.shape[1])
            new[: keep.numel()] = old[keep]
            setattr(self, name, new)
        self.capacity = capacity
        self.size = keep.numel()
        self.pos = self.size % capacity

    def sample(self, batch_size: int) -> ReplayBufferSamples:
        if self.size == 0:
            raise RuntimeError("The model buffer is empty: generate model rollouts before sampling it.")
        idx = th.randint(self.size, (batch_size,), device=self.observations.device)
        return ReplayBufferSamples(
            self.observations[idx], self.actions[idx], self.next_observations[idx], self.dones[idx], self.rewards[idx]
        )


def stacked(samples: ReplayBufferSamples, k: int) -> ReplayBufferSamples:
    """``samples`` of ``k * n`` transitions as ``k`` batches of ``n``: each field ``[k, n, ...]``."""
    return ReplayBufferSamples(*(x.unflatten(0, (k, -1)) for x in samples[:5]))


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


class Rollouts(NamedTuple):
    """What a batch of branched rollouts visited."""

    states: th.Tensor
    """``[m, obs_dim]``: every state an action was taken in (the procedure's own states)."""
    rollout_ids: th.Tensor
    """``[m]``: the rollout (the index of its start state) each state belongs to."""
    disagreement: float
    """The mean width of the ensemble's confidence set along the rollouts (eq. 5)."""


@th.inference_mode()
def branched_rollouts(
    model_env: ModelEnv,
    policy: Callable[[th.Tensor], th.Tensor],
    start_obs: th.Tensor,
    length: int,
    buffer: ModelBuffer | None = None,
) -> Rollouts:
    """
    Roll the policy out in the model for ``length`` steps from every start state at once,
    adding every transition to ``buffer`` (off-policy learners). Rollouts stop where they
    terminate; with ``mode="ensemble"`` each keeps one elite member throughout.

    :param model_env: The model and the mode it is stepped in.
    :param policy: Maps observations to (sampled) actions in the replay buffer's scale.
    :param start_obs: ``[n, obs_dim]`` real states to branch from.
    :param length: Steps per rollout.
    :param buffer: Where transitions go (``None``: only the visited states are returned).
    """
    obs = start_obs
    members = model_env.draw_members(obs.shape[0])
    ids = th.arange(obs.shape[0], device=obs.device)
    visited, visited_ids, disagreements = [], [], []
    for _ in range(length):
        if obs.shape[0] == 0:
            break
        actions = policy(obs)
        transition = model_env.step(obs, actions, members)
        keep = transition.finite
        if buffer is not None:
            buffer.add(obs[keep], actions[keep], transition.rewards[keep], transition.next_obs[keep], transition.dones[keep])
        visited.append(obs)
        visited_ids.append(ids)
        disagreements.append(transition.disagreement)
        alive = keep & ~transition.dones
        obs, ids = transition.next_obs[alive], ids[alive]
        members = None if members is None else members[alive]
    disagreement = float(th.stack(disagreements).mean()) if disagreements else 0.0
    if not visited:
        return Rollouts(start_obs[:0], ids[:0], disagreement)
    return Rollouts(th.cat(visited), th.cat(visited_ids), disagreement)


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
def imagined_trajectories(model_env: ModelEnv, actor: Actor, start_obs: th.Tensor, length: int) -> Trajectories:
    """
    Sample ``length``-step trajectories of ``actor`` in the model from every start state at
    once, keeping the batch shape (terminated rollouts are masked, not dropped); with
    ``mode="ensemble"`` each trajectory keeps one elite member throughout.

    :param model_env: The model and the mode it is stepped in.
    :param actor: A tanh-squashed Gaussian actor.
    :param start_obs: ``[n, obs_dim]`` real states.
    :param length: Horizon.
    """
    obs = start_obs
    members = model_env.draw_members(obs.shape[0])
    valid = th.ones(obs.shape[0], dtype=th.bool, device=obs.device)
    columns: dict[str, list[th.Tensor]] = {key: [] for key in ("obs", "gaussian", "log_prob", "reward", "done", "valid")}
    disagreements = []
    for _ in range(length):
        mean, log_std, _ = actor.get_action_dist_params(obs)
        gaussian = mean + log_std.exp() * th.randn_like(mean)
        transition = model_env.step(obs, th.tanh(gaussian), members)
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
