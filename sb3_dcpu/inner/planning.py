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

from sb3_dcpu.dynamics.model_env import ModelEnv

PLANNING_MODES = ("mean", "ensemble", "mixture", "member")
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
    """``[particles, B, horizon, obs_dim]``: one trajectory per elite member (``"ensemble"``), else one
    (:meth:`~sb3_dcpu.dynamics.model_env.ModelEnv.start_particles`)."""
    valid: th.Tensor
    """``[particles, B, horizon]``: False once a particle's trajectory has terminated."""


class ModelPredictiveControl:
    """
    CEM over ``horizon``-step action sequences, valued by the discounted sum of rewards the
    model predicts (no terminal value, as in PETS and POPLIN), in the model env it is given:
    the mean model (``"mean"``), the expectation over the elite members, each propagating its
    own particle (``"ensemble"``), a member drawn per plan and step (``"mixture"``), or one
    member (``"member"``).

    With ``search_space="parameters"`` (POPLIN-P) CEM searches additive perturbations of the
    policy's action head (the last linear layer, ``actor.mu``), one per plan and shared over
    its horizon (POPLIN's "uni" variant). Perturbing the head only keeps the search space at
    ``action_dim * (latent_dim + 1)`` numbers whatever the network's depth (all weights of a
    256-unit actor on Pendulum are ~67,000 per candidate), and the head's output is linear in them.

    :param horizon: Planning horizon.
    :param population: Candidate sequences per CEM round.
    :param elites: Sequences the sampling Gaussian is refitted to.
    :param iterations: CEM rounds.
    :param init_std: Initial std of the sampling Gaussian: around the policy's actions
        (``"actions"``), or of the head's bias perturbation (``"parameters"``; its weights'
        perturbation is ``init_std / sqrt(latent_dim)``, so that the perturbation of the
        pre-tanh action has a similar size whatever the width).
    :param gamma: Discount of the predicted rewards (those after a termination do not count).
    :param search_space: ``"actions"`` (POPLIN-A) or ``"parameters"`` (POPLIN-P).
    """

    def __init__(
        self,
        horizon: int,
        population: int,
        elites: int,
        iterations: int,
        init_std: float,
        gamma: float,
        search_space: str = "actions",
    ) -> None:
        if search_space not in SEARCH_SPACES:
            raise ValueError(f"search_space={search_space!r} is not a search space: use one of {SEARCH_SPACES}.")
        self.search_space = search_space
        self.horizon = horizon
        self.population = population
        self.elites = elites
        self.iterations = iterations
        self.init_std = init_std
        self.gamma = gamma

    @staticmethod
    def _step(model_env: ModelEnv, particles: th.Tensor, actions: th.Tensor) -> tuple[th.Tensor, th.Tensor, th.Tensor]:
        """
        One step of every particle.

        :return: next particles ``[P, n, obs_dim]``, rewards ``[P, n]`` (0 where the prediction
            is not finite) and ``[P, n]`` ends (a termination or a non-finite prediction).
        """
        transition = model_env.step_particles(particles, actions)
        return transition.next_obs, transition.rewards * transition.finite, transition.dones | ~transition.finite

    def returns(self, obs: th.Tensor, sequences: th.Tensor, model_env: ModelEnv) -> th.Tensor:
        """
        Predicted discounted returns of action sequences, averaged over the particles.

        :param obs: ``[B, obs_dim]`` start states.
        :param sequences: ``[B, N, horizon, action_dim]`` candidates in [-1, 1].
        :param model_env: The model the sequences are valued in.
        :return: ``[B, N]``
        """
        B, N, H, A = sequences.shape
        particles = model_env.start_particles(obs.repeat_interleave(N, dim=0))
        actions = sequences.reshape(B * N, H, A)
        total = particles.new_zeros(particles.shape[:2])
        alive = th.ones_like(total)
        for t in range(H):
            particles, rewards, ended = self._step(model_env, particles, actions[:, t])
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
        model_env: ModelEnv,
        perturbation: th.Tensor | None = None,
    ) -> th.Tensor:
        """
        The policy's deterministic actions ``[n, horizon, action_dim]`` along its rollout in the
        model from ``obs`` ``[n, obs_dim]`` (under the mean model where ``model_env`` propagates
        the ensemble: one particle is enough to decode a sequence): CEM's start (POPLIN-A), or
        with ``perturbation`` (see ``head_actions``) a POPLIN-P candidate's action sequence.
        """
        if model_env.mode == "ensemble":
            model_env = model_env.in_mode("mean")
        state, actions = obs.unsqueeze(0), []
        for _ in range(self.horizon):
            actions.append(self.head_actions(actor, state[0], perturbation))
            state, _, _ = self._step(model_env, state, actions[-1])
        return th.stack(actions, dim=1)

    def _parameter_search(self, actor: Actor, obs: th.Tensor, model_env: ModelEnv) -> th.Tensor:
        """POPLIN-P: CEM over the head's perturbations; returns the best mean's action sequences."""
        batch, (action_dim, latent_dim) = len(obs), actor.mu.weight.shape
        std = obs.new_full((action_dim, latent_dim + 1), self.init_std / math.sqrt(latent_dim))
        std[:, -1] = self.init_std

        def objective(candidates: th.Tensor) -> th.Tensor:  # [B, N, action_dim, latent_dim + 1] -> [B, N]
            n = candidates.shape[1]
            flat = candidates.reshape(batch * n, action_dim, latent_dim + 1)
            sequences = self.policy_sequence(actor, obs.repeat_interleave(n, dim=0), model_env, flat)
            return self.returns(obs, sequences.reshape(batch, n, self.horizon, action_dim), model_env)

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
        return self.policy_sequence(actor, obs, model_env, best)

    @th.inference_mode()
    def plan(self, actor: Actor, obs: th.Tensor, model_env: ModelEnv) -> Plan:
        """
        Plan from every state of ``obs`` at once.

        :param actor: The policy whose actions (or parameters) start the search.
        :param obs: ``[B, obs_dim]`` start states.
        :param model_env: The model planned in, in mode ``"mean"``, ``"ensemble"``, ``"mixture"`` or ``"member"``.
        """
        if model_env.mode not in PLANNING_MODES:
            raise ValueError(f"mode={model_env.mode!r} is not a planning mode: use one of {PLANNING_MODES}.")
        if self.search_space == "parameters":
            actions = self._parameter_search(actor, obs, model_env)
        else:
            actions = cem(
                lambda candidates: self.returns(obs, candidates, model_env),
                self.policy_sequence(actor, obs, model_env),
                self.init_std,
                self.iterations,
                self.population,
                self.elites,
            )
        particles = model_env.start_particles(obs)
        alive = th.ones(particles.shape[:2], dtype=th.bool, device=obs.device)
        states, valid = [], []
        for t in range(self.horizon):
            states.append(particles)
            valid.append(alive)
            particles, _, ended = self._step(model_env, particles, actions[:, t])
            alive = alive & ~ended
        return Plan(actions, th.stack(states, dim=2), th.stack(valid, dim=2))
