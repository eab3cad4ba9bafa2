"""Branched model rollouts (MBPO style) and the preallocated buffers that hold them."""

from collections.abc import Callable

import torch as th
from stable_baselines3.common.type_aliases import ReplayBufferSamples

from sb3_dcpu.dynamics.ensemble import DynamicsEnsemble
from sb3_dcpu.dynamics.termination import TerminationFn

RewardFn = Callable[[th.Tensor, th.Tensor, th.Tensor], th.Tensor]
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


@th.inference_mode()
def branched_rollouts(
    dynamics: DynamicsEnsemble,
    policy: Callable[[th.Tensor], th.Tensor],
    start_obs: th.Tensor,
    length: int,
    buffer: ModelBuffer,
    mode: str = "ensemble",
    member: int | None = None,
    reward_fn: RewardFn | None = None,
    termination_fn: TerminationFn | None = None,
    unscale_action: Callable[[th.Tensor], th.Tensor] | None = None,
) -> float:
    """
    Roll the policy out in the model for ``length`` steps from every start state at once,
    adding every transition to ``buffer``. Rollouts that terminate stop there.

    :param dynamics: The fitted ensemble.
    :param policy: Maps observations to (sampled) actions in the replay buffer's scale.
    :param start_obs: ``[n, obs_dim]`` real states to branch from.
    :param length: Steps per rollout.
    :param buffer: Where transitions go.
    :param mode: ``"mean"``, ``"ensemble"`` or ``"member"`` (see :meth:`DynamicsEnsemble.step`).
    :param member: The member for ``mode="member"``.
    :param reward_fn: Known reward ``(obs, env_action, next_obs) -> [n]``; else the learned one.
    :param termination_fn: Known termination ``(obs, env_action, next_obs) -> [n] bool``.
    :param unscale_action: Maps buffer-scale actions to env actions for the two functions.
    :return: The mean ensemble disagreement along the rollouts.
    """
    obs = start_obs
    disagreements = []
    for _ in range(length):
        if obs.shape[0] == 0:
            break
        actions = policy(obs)
        step = dynamics.step(obs, actions, mode=mode, member=member)
        env_actions = actions if unscale_action is None else unscale_action(actions)
        reward = step.reward if reward_fn is None else reward_fn(obs, env_actions, step.next_obs)
        assert reward is not None, "The ensemble learns no reward, so a reward_fn is required."
        if termination_fn is None:
            dones = th.zeros(obs.shape[0], dtype=th.bool, device=obs.device)
        else:
            dones = termination_fn(obs, env_actions, step.next_obs)
        buffer.add(obs, actions, reward, step.next_obs, dones)
        disagreements.append(step.disagreement)
        obs = step.next_obs[~dones]
    return float(th.stack(disagreements).mean()) if disagreements else 0.0
