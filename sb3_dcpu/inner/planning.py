"""Model-predictive control: the cross-entropy method over action sequences under the ensemble.

The planner of the ``inner_optimizer="mpc"`` back end (paper, Algorithm 4; POPLIN, Wang &
Ba 2019). CEM searches either the action sequences themselves, starting at the policy's own
actions along a model rollout (POPLIN-A), or perturbations of the policy's parameters, each
decoded into the perturbed policy's actions along its model rollout (POPLIN-P); both are
valued by the model's predicted return.
"""

import math
from collections.abc import Callable
from typing import NamedTuple

import torch as th
from stable_baselines3.sac.policies import Actor

from sb3_dcpu.dynamics.ensemble import DynamicsEnsemble
from sb3_dcpu.dynamics.termination import TerminationFn
from sb3_dcpu.rollouts import RewardFn

PLANNING_MODES = ("mean", "ensemble", "member")
SEARCH_SPACES = ("actions", "parameters")
# CEM's initial std per search space when none is given. Parameters: pre-tanh units, because a
# trained actor's tanh saturates (swing-up on Pendulum-v1: pre-tanh means near 4 on 90% of the
# states), where a perturbation of 0.5 moves its actions by 0.02 and one of 3 by about 0.3.
DEFAULT_INIT_STD = {"actions": 0.5, "parameters": 3.0}


def cem(
    objective: Callable[[th.Tensor], th.Tensor],
    mean: th.Tensor,
    std: float | th.Tensor,
    iterations: int,
    population: int,
    elites: int,
    low: float = -1.0,
    high: float = 1.0,
    min_std: float = 1e-3,
) -> th.Tensor:
    """
    Maximize ``objective`` with the cross-entropy method, for a batch of problems at once.

    :param objective: Maps candidates ``[B, population, *shape]`` to values ``[B, population]``.
    :param mean: Initial mean of the sampling Gaussian, ``[B, *shape]``.
    :param std: Its initial standard deviation (a float or a tensor broadcastable to ``mean``).
    :param iterations: Rounds of sampling and refitting.
    :param population: Candidates per round and problem.
    :param elites: The best candidates the Gaussian is refitted to.
    :param low: Lower bound of every coordinate (candidates are clipped).
    :param high: Upper bound.
    :param min_std: Floor of the refitted std (keeps the search from collapsing early).
    :return: The final mean, ``[B, *shape]``.
    """
    std_tensor = th.as_tensor(std, dtype=mean.dtype, device=mean.device).expand_as(mean).clone()
    batch, shape = mean.shape[0], mean.shape[1:]
    for _ in range(iterations):
        noise = th.randn(batch, population, *shape, dtype=mean.dtype, device=mean.device)
        candidates = (mean.unsqueeze(1) + std_tensor.unsqueeze(1) * noise).clamp(low, high)
        values = objective(candidates)
        best = values.topk(elites, dim=1).indices
        chosen = candidates.gather(1, best.view(batch, elites, *([1] * len(shape))).expand(-1, -1, *shape))
        mean = chosen.mean(dim=1)
        std_tensor = chosen.std(dim=1, unbiased=False).clamp_min(min_std)
    return mean


class Plan(NamedTuple):
    """A planned action sequence and the states the model visits along it."""

    actions: th.Tensor
    """``[B, horizon, action_dim]`` in the policy's [-1, 1] scale."""
    states: th.Tensor
    """``[particles, B, horizon, obs_dim]``: one trajectory per elite member (``"ensemble"``), else one."""
    valid: th.Tensor
    """``[particles, B, horizon]``: False once a particle's trajectory has terminated."""


class ModelPredictiveControl:
    """
    CEM over ``horizon``-step action sequences, valued by the discounted sum of rewards the
    model predicts (no terminal value, as in PETS and POPLIN).

    With ``search_space="parameters"`` (POPLIN-P) CEM searches additive perturbations of the
    policy's action head (the last linear layer, ``actor.mu``), one per plan and shared over
    its horizon (POPLIN's "uni" variant). Perturbing the head only keeps the search space at
    ``action_dim * (latent_dim + 1)`` numbers whatever the network's depth (all weights of a
    256-unit actor on Pendulum are ~67,000 per candidate), and the head's output is linear in them.

    :param dynamics: The fitted ensemble.
    :param horizon: Planning horizon.
    :param population: Candidate sequences per CEM round.
    :param elites: Sequences the sampling Gaussian is refitted to.
    :param iterations: CEM rounds.
    :param init_std: Initial std of the sampling Gaussian: around the policy's actions
        (``"actions"``), or of the head's bias perturbation (``"parameters"``; its weights'
        perturbation is ``init_std / sqrt(latent_dim)``, so that the perturbation of the
        pre-tanh action has a similar size whatever the width).
    :param gamma: Discount of the predicted rewards.
    :param reward_fn: Known reward ``(obs, env_action, next_obs) -> [n]``; else the learned one.
    :param termination_fn: Known termination; rewards after a termination do not count.
    :param unscale_action: Maps [-1, 1] actions to env actions for the two functions.
    :param search_space: ``"actions"`` (POPLIN-A) or ``"parameters"`` (POPLIN-P).
    """

    def __init__(
        self,
        dynamics: DynamicsEnsemble,
        horizon: int,
        population: int,
        elites: int,
        iterations: int,
        init_std: float,
        gamma: float,
        reward_fn: RewardFn | None = None,
        termination_fn: TerminationFn | None = None,
        unscale_action: Callable[[th.Tensor], th.Tensor] | None = None,
        search_space: str = "actions",
    ) -> None:
        if search_space not in SEARCH_SPACES:
            raise ValueError(f"search_space={search_space!r} is not a search space: use one of {SEARCH_SPACES}.")
        self.search_space = search_space
        self.dynamics = dynamics
        self.horizon = horizon
        self.population = population
        self.elites = elites
        self.iterations = iterations
        self.init_std = init_std
        self.gamma = gamma
        self.reward_fn = reward_fn
        self.termination_fn = termination_fn
        self.unscale_action = unscale_action

    def _particles(self, obs: th.Tensor, mode: str) -> th.Tensor:
        """``[P, n, obs_dim]`` start particles: one per elite member (``"ensemble"``), else one."""
        if mode == "ensemble":
            return obs.unsqueeze(0).expand(len(self.dynamics.elite_indices), -1, -1)
        return obs.unsqueeze(0)

    def _step(
        self, particles: th.Tensor, actions: th.Tensor, mode: str, member: int | None
    ) -> tuple[th.Tensor, th.Tensor, th.Tensor]:
        """
        One step of every particle.

        :return: next particles ``[P, n, obs_dim]`` (non-finite predictions zeroed), rewards
            ``[P, n]`` and ``[P, n]`` ends (a termination or a non-finite prediction).
        """
        P, n, _ = particles.shape
        if mode == "ensemble":
            # Every member advances its own particle; the elites' rows are kept.
            elites = self.dynamics.elite_indices
            full = particles.new_zeros(self.dynamics.ensemble_size, n, particles.shape[-1])
            full[elites] = particles
            next_full, reward_full = self.dynamics.step_members(full, actions)
            next_obs = next_full[elites]
            rewards = None if reward_full is None else reward_full[elites]
        else:
            step = self.dynamics.step(particles[0], actions, mode=mode, member=member)
            next_obs = step.next_obs.unsqueeze(0)
            rewards = None if step.reward is None else step.reward.unsqueeze(0)
        ended = th.zeros(P, n, dtype=th.bool, device=particles.device)
        if self.reward_fn is not None or self.termination_fn is not None:
            flat_obs, flat_next = particles.reshape(P * n, -1), next_obs.reshape(P * n, -1)
            env_actions = actions if self.unscale_action is None else self.unscale_action(actions)
            flat_actions = env_actions.unsqueeze(0).expand(P, -1, -1).reshape(P * n, -1)
            if self.reward_fn is not None:
                rewards = self.reward_fn(flat_obs, flat_actions, flat_next).reshape(P, n)
            if self.termination_fn is not None:
                ended = self.termination_fn(flat_obs, flat_actions, flat_next).reshape(P, n)
        assert rewards is not None, "The ensemble learns no reward, so a reward_fn is required."
        finite = th.isfinite(next_obs).all(dim=-1) & th.isfinite(rewards)
        return th.nan_to_num(next_obs), th.nan_to_num(rewards) * finite, ended | ~finite

    def returns(self, obs: th.Tensor, sequences: th.Tensor, mode: str, member: int | None = None) -> th.Tensor:
        """
        Predicted discounted returns of action sequences, averaged over the particles.

        :param obs: ``[B, obs_dim]`` start states.
        :param sequences: ``[B, N, horizon, action_dim]`` candidates in [-1, 1].
        :return: ``[B, N]``
        """
        B, N, H, A = sequences.shape
        particles = self._particles(obs.repeat_interleave(N, dim=0), mode)
        actions = sequences.reshape(B * N, H, A)
        total = particles.new_zeros(particles.shape[:2])
        alive = th.ones_like(total)
        for t in range(H):
            particles, rewards, ended = self._step(particles, actions[:, t], mode, member)
            total = total + (self.gamma**t) * rewards * alive  # the terminating step's reward counts
            alive = alive * (~ended).float()
        return total.mean(dim=0).reshape(B, N)

    @staticmethod
    def head_actions(actor: Actor, obs: th.Tensor, perturbation: th.Tensor | None) -> th.Tensor:
        """
        The actor's deterministic actions ``[n, action_dim]`` at ``obs``, with its head's
        parameters perturbed by ``perturbation`` ``[n, action_dim, latent_dim + 1]`` (weights,
        then the bias) where given.
        """
        latent = actor.latent_pi(actor.extract_features(obs, actor.features_extractor))
        mean = actor.mu(latent)
        if perturbation is not None:
            mean = mean + th.einsum("nl,nal->na", latent, perturbation[..., :-1]) + perturbation[..., -1]
        return th.tanh(mean)  # the squashed Gaussian's mode, as actor(obs, deterministic=True)

    @th.inference_mode()
    def policy_sequence(
        self,
        actor: Actor,
        obs: th.Tensor,
        mode: str,
        member: int | None = None,
        perturbation: th.Tensor | None = None,
    ) -> th.Tensor:
        """
        The policy's deterministic actions ``[n, horizon, action_dim]`` along its rollout in the
        model from ``obs`` ``[n, obs_dim]``: CEM's start (POPLIN-A), or with ``perturbation``
        (see ``head_actions``) a POPLIN-P candidate's action sequence.
        """
        rollout_mode = "mean" if mode == "ensemble" else mode  # one particle is enough to decode a sequence
        state, actions = obs.unsqueeze(0), []
        for _ in range(self.horizon):
            actions.append(self.head_actions(actor, state[0], perturbation))
            state, _, _ = self._step(state, actions[-1], rollout_mode, member)
        return th.stack(actions, dim=1)

    def _parameter_search(self, actor: Actor, obs: th.Tensor, mode: str, member: int | None) -> th.Tensor:
        """POPLIN-P: CEM over the head's perturbations; returns the best mean's action sequences."""
        batch, (action_dim, latent_dim) = len(obs), actor.mu.weight.shape
        std = obs.new_full((action_dim, latent_dim + 1), self.init_std / math.sqrt(latent_dim))
        std[:, -1] = self.init_std

        def objective(candidates: th.Tensor) -> th.Tensor:  # [B, N, action_dim, latent_dim + 1] -> [B, N]
            n = candidates.shape[1]
            flat = candidates.reshape(batch * n, action_dim, latent_dim + 1)
            sequences = self.policy_sequence(actor, obs.repeat_interleave(n, dim=0), mode, member, flat)
            return self.returns(obs, sequences.reshape(batch, n, self.horizon, action_dim), mode, member)

        best = cem(
            objective,
            obs.new_zeros(batch, action_dim, latent_dim + 1),
            std,
            self.iterations,
            self.population,
            self.elites,
            low=-math.inf,
            high=math.inf,
        )
        return self.policy_sequence(actor, obs, mode, member, best)

    @th.inference_mode()
    def plan(self, actor: Actor, obs: th.Tensor, mode: str, member: int | None = None) -> Plan:
        """
        Plan from every state of ``obs`` at once.

        :param actor: The policy whose actions (or parameters) start the search.
        :param obs: ``[B, obs_dim]`` start states.
        :param mode: ``"mean"`` (the mean model), ``"ensemble"`` (the expectation over the
            elite members, each propagating its own particle) or ``"member"``.
        :param member: The member of ``mode="member"``.
        """
        if mode not in PLANNING_MODES:
            raise ValueError(f"mode={mode!r} is not a planning mode: use one of {PLANNING_MODES}.")
        if self.search_space == "parameters":
            actions = self._parameter_search(actor, obs, mode, member)
        else:
            actions = cem(
                lambda candidates: self.returns(obs, candidates, mode, member),
                self.policy_sequence(actor, obs, mode, member),
                self.init_std,
                self.iterations,
                self.population,
                self.elites,
            )
        particles = self._particles(obs, mode)
        alive = th.ones(particles.shape[:2], dtype=th.bool, device=obs.device)
        states, valid = [], []
        for t in range(self.horizon):
            states.append(particles)
            valid.append(alive)
            particles, _, ended = self._step(particles, actions[:, t], mode, member)
            alive = alive & ~ended
        return Plan(actions, th.stack(states, dim=2), th.stack(valid, dim=2))
