"""Policies of DCPU: the executed actor, the intermediate actor, a frozen copy, and their critics."""

from typing import Any

import numpy as np
import torch as th
from gymnasium import spaces
from stable_baselines3.common.policies import BaseModel
from stable_baselines3.common.preprocessing import get_action_dim
from stable_baselines3.common.torch_layers import BaseFeaturesExtractor, create_mlp
from stable_baselines3.common.type_aliases import PyTorchObs, Schedule
from stable_baselines3.sac.policies import Actor, SACPolicy
from torch import nn

from sb3_dcpu.ensemble_layers import EnsembleMLP


class EnsembleCritic(BaseModel):
    """
    ``n_critics`` Q-networks evaluated as one batched network (one ``baddbmm`` per layer).

    :param observation_space: Observation space.
    :param action_space: Action space.
    :param net_arch: Hidden layer widths.
    :param features_extractor: The features extractor.
    :param features_dim: Number of features.
    :param activation_fn: Hidden activation.
    :param normalize_images: Whether to divide image observations by 255.
    :param n_critics: Number of Q-networks (the target is their minimum).
    :param share_features_extractor: Whether the extractor is shared with the actor (then
        it is not trained by the critic loss).
    """

    features_extractor: BaseFeaturesExtractor

    def __init__(
        self,
        observation_space: spaces.Space,
        action_space: spaces.Box,
        net_arch: list[int],
        features_extractor: BaseFeaturesExtractor,
        features_dim: int,
        activation_fn: type[nn.Module] = nn.ReLU,
        normalize_images: bool = True,
        n_critics: int = 2,
        share_features_extractor: bool = False,
    ) -> None:
        super().__init__(
            observation_space, action_space, features_extractor=features_extractor, normalize_images=normalize_images
        )
        self.share_features_extractor = share_features_extractor
        self.n_critics = n_critics
        self.q_net = EnsembleMLP(n_critics, features_dim + get_action_dim(action_space), 1, net_arch, activation_fn)

    def forward(self, obs: PyTorchObs, actions: th.Tensor) -> th.Tensor:
        """:return: Q-values of every head, ``[n_critics, batch, 1]``."""
        with th.set_grad_enabled(not self.share_features_extractor and th.is_grad_enabled()):
            features = self.extract_features(obs, self.features_extractor)
        return self.q_net(th.cat([features, actions], dim=1))


class ValueNetwork(BaseModel):
    """
    A state-value network ``V(s)`` (the critic of the PPO and BPTT back ends).

    :param observation_space: Observation space.
    :param action_space: Action space.
    :param net_arch: Hidden layer widths.
    :param features_extractor: The features extractor.
    :param features_dim: Number of features.
    :param activation_fn: Hidden activation.
    :param normalize_images: Whether to divide image observations by 255.
    """

    features_extractor: BaseFeaturesExtractor

    def __init__(
        self,
        observation_space: spaces.Space,
        action_space: spaces.Box,
        net_arch: list[int],
        features_extractor: BaseFeaturesExtractor,
        features_dim: int,
        activation_fn: type[nn.Module] = nn.ReLU,
        normalize_images: bool = True,
    ) -> None:
        super().__init__(
            observation_space, action_space, features_extractor=features_extractor, normalize_images=normalize_images
        )
        self.v_net = nn.Sequential(*create_mlp(features_dim, 1, net_arch, activation_fn))

    def forward(self, obs: PyTorchObs) -> th.Tensor:
        """:return: ``[batch, 1]``"""
        return self.v_net(self.extract_features(obs, self.features_extractor))


class DCPUPolicy(SACPolicy):
    """
    The networks of DCPU's dual policy update.

    - ``actor``: the executed policy pi_t (updated by the conservative exploration update),
      with ``critic``/``critic_target`` valuing it under the ensemble.
    - ``actor_q``: the intermediate policy q_t (updated by the locally greedy update), with
      ``critic_q``/``critic_q_target`` valuing it under the mean model.
    - ``actor_prev``: a frozen copy of pi_{t-1}, the reference of the local trust region.

    All critics are :class:`EnsembleCritic`. Arguments are those of SB3's ``SACPolicy``
    (``net_arch``, ``activation_fn``, ``log_std_init``, ``n_critics``, ...) except gSDE,
    which DCPU does not support, plus:

    :param hallucination_dim: Extra actor outputs ``u`` in [-1, 1] (HUCRL's hallucinated
        control, ``exploration="ofu"``): the actors and critics work on ``(a, u)``, while
        ``predict`` and the real env only ever see ``a``.
    :param value_functions: Also build state-value networks ``value`` (for pi) and
        ``value_q`` (for q), the critics of the PPO and BPTT back ends.
    """

    actor_q: Actor
    actor_prev: Actor
    critic: EnsembleCritic  # type: ignore[assignment]
    critic_target: EnsembleCritic  # type: ignore[assignment]
    critic_q: EnsembleCritic
    critic_q_target: EnsembleCritic
    value: ValueNetwork
    value_q: ValueNetwork

    def __init__(self, *args: Any, hallucination_dim: int = 0, value_functions: bool = False, **kwargs: Any) -> None:
        if kwargs.get("use_sde"):
            raise ValueError("DCPU does not support gSDE (use_sde=True): its trust regions need Gaussian actors.")
        self.hallucination_dim = hallucination_dim
        self.value_functions = value_functions
        if kwargs.get("optimizer_class", th.optim.Adam) is th.optim.Adam and kwargs.get("optimizer_kwargs") is None:
            # One fused kernel per step instead of a loop over parameters (torch >= 2.4, CPU and CUDA).
            kwargs["optimizer_kwargs"] = {"fused": True}
        super().__init__(*args, **kwargs)

    def _build(self, lr_schedule: Schedule) -> None:
        if self.hallucination_dim > 0:
            # The learners act in the extended space (a, u); ``self.action_space`` stays the real one.
            real = self.action_space
            assert isinstance(real, spaces.Box)
            extended = spaces.Box(-1.0, 1.0, (real.shape[0] + self.hallucination_dim,), dtype=np.float32)
            self.actor_kwargs["action_space"] = extended
            self.critic_kwargs["action_space"] = extended
        super()._build(lr_schedule)
        self.actor_q = self.make_actor()
        self.actor_q.load_state_dict(self.actor.state_dict())
        self.actor_q.optimizer = self.optimizer_class(self.actor_q.parameters(), lr=lr_schedule(1), **self.optimizer_kwargs)  # type: ignore[call-arg]
        self.actor_prev = self.make_actor()
        self.actor_prev.load_state_dict(self.actor.state_dict())
        self.actor_prev.requires_grad_(False)
        self.actor_prev.set_training_mode(False)

        if self.share_features_extractor:
            self.critic_q = self.make_critic(features_extractor=self.actor_q.features_extractor)
            critic_q_parameters = [p for name, p in self.critic_q.named_parameters() if "features_extractor" not in name]
        else:
            self.critic_q = self.make_critic(features_extractor=None)
            critic_q_parameters = list(self.critic_q.parameters())
        self.critic_q.optimizer = self.optimizer_class(critic_q_parameters, lr=lr_schedule(1), **self.optimizer_kwargs)  # type: ignore[call-arg]
        self.critic_q_target = self.make_critic(features_extractor=None)
        self.critic_q_target.load_state_dict(self.critic_q.state_dict())
        self.critic_q_target.set_training_mode(False)
        if self.value_functions:
            for name in ("value", "value_q"):
                value_kwargs = self._update_features_extractor(self.net_args, None)
                value_kwargs["net_arch"] = self.critic_kwargs["net_arch"]
                value_net = ValueNetwork(**value_kwargs).to(self.device)
                value_net.optimizer = self.optimizer_class(value_net.parameters(), lr=lr_schedule(1), **self.optimizer_kwargs)  # type: ignore[call-arg]
                setattr(self, name, value_net)

    def make_critic(self, features_extractor: BaseFeaturesExtractor | None = None) -> EnsembleCritic:  # type: ignore[override]
        critic_kwargs = self._update_features_extractor(self.critic_kwargs, features_extractor)
        return EnsembleCritic(**critic_kwargs).to(self.device)

    def _predict(self, observation: PyTorchObs, deterministic: bool = False) -> th.Tensor:
        # Only the real action leaves the policy: hallucinated controls never reach an env.
        return self.actor(observation, deterministic)[:, : get_action_dim(self.action_space)]

    def _get_constructor_parameters(self) -> dict[str, Any]:
        data = super()._get_constructor_parameters()
        return {**data, "hallucination_dim": self.hallucination_dim, "value_functions": self.value_functions}

    @staticmethod
    def hand_on(source: Actor, target: Actor) -> None:
        """
        Start ``target`` where ``source`` is: its weights and its Adam moments. pi_{t-1} -> q_t ->
        pi_t is one sequence of parameters, each procedure continuing the previous one's step,
        so the optimizer state travels with the weights rather than restarting each time.
        """
        target.load_state_dict(source.state_dict())
        target.optimizer.load_state_dict(source.optimizer.state_dict())

    def set_training_mode(self, mode: bool) -> None:
        super().set_training_mode(mode)
        self.actor_q.set_training_mode(mode)
        self.critic_q.set_training_mode(mode)
        if self.value_functions:
            self.value.set_training_mode(mode)
            self.value_q.set_training_mode(mode)


MlpPolicy = DCPUPolicy
