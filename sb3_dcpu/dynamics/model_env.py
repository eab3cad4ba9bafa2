"""The learned model as an environment: the ensemble's transitions with the known reward and termination functions."""

import math
from collections.abc import Callable
from typing import NamedTuple

import torch as th

from sb3_dcpu.dynamics.ensemble import DynamicsEnsemble
from sb3_dcpu.dynamics.reward import RewardFn
from sb3_dcpu.dynamics.termination import TerminationFn

MODES = ("mean", "ensemble", "mixture", "member", "optimistic")


class ModelTransition(NamedTuple):
    """One batched model transition, ``[n, ·]`` (or ``[particles, n, ·]`` from :meth:`ModelEnv.step_particles`)."""

    next_obs: th.Tensor
    rewards: th.Tensor
    """The known reward where a ``reward_fn`` is given, else the learned one."""
    dones: th.Tensor
    """The known termination (always False without a ``termination_fn``)."""
    finite: th.Tensor
    """Whether the prediction is finite; NaN/inf values are replaced by finite numbers, so discard the other rows."""
    disagreement: th.Tensor
    """The mean width of the ensemble's confidence set at the states (eq. 5), a scalar; NaN where
    every elite member propagates its own particles (not measured there)."""


class ModelEnv:
    """
    One model transition for a batch of states and (learner-scale) actions: the dynamics
    ensemble stepped in one mode, plus the known reward and termination functions, where given.

    The modes: ``"mean"``, the mean model (the mean over the elites of the members' means);
    ``"ensemble"``, each row from one elite member, kept for a whole trajectory
    (:meth:`draw_members`) or drawn for each row of a step (sampling its Gaussian when
    probabilistic), or, in :meth:`step_particles`, every elite member propagating its own
    particles; ``"mixture"``, each row of every step from an elite member drawn for that step
    alone (MBPO's sampler: the values are those of the mixture MDP, not an expectation over
    models); ``"member"``, member ``member`` alone; ``"optimistic"``, HUCRL's hallucinated
    control: the next state ``mu + beta * sigma * u`` inside the confidence set, ``u`` in
    [-1, 1] the trailing ``hallucination_dim`` action columns (the reward is the mean
    prediction). The calibration temperature scales each member's deviation from the elites'
    mean.

    :param dynamics: The fitted ensemble.
    :param mode: ``"mean"``, ``"ensemble"``, ``"mixture"``, ``"member"`` or ``"optimistic"``.
    :param member: The member of ``mode="member"``.
    :param reward_fn: Known reward ``(obs, env_action, next_obs) -> [n]``; else the learned one.
    :param termination_fn: Known termination ``(obs, env_action, next_obs) -> [n] bool``.
    :param unscale_action: Maps learner-scale actions to env actions for the two functions.
    :param hallucination_dim: Trailing action columns that are hallucinated controls ``u``
        (``mode="optimistic"``: the observation size); the model and the two functions see only
        the real action.
    :param beta: Confidence-set width of ``mode="optimistic"``.
    """

    def __init__(
        self,
        dynamics: DynamicsEnsemble,
        mode: str = "mean",
        member: int | None = None,
        reward_fn: RewardFn | None = None,
        termination_fn: TerminationFn | None = None,
        unscale_action: Callable[[th.Tensor], th.Tensor] | None = None,
        hallucination_dim: int = 0,
        beta: float = 1.0,
    ) -> None:
        if mode not in MODES:
            raise ValueError(f"mode={mode!r} is not a model env mode: use one of {MODES}.")
        if mode == "member" and not (isinstance(member, int) and 0 <= member < dynamics.ensemble_size):
            raise ValueError(f"member={member!r} is not a member index in [0, {dynamics.ensemble_size}).")
        if mode == "optimistic" and hallucination_dim != dynamics.obs_dim:
            raise ValueError(
                f"mode='optimistic' needs one hallucinated control per observation dimension: "
                f"hallucination_dim={hallucination_dim}, expected {dynamics.obs_dim}."
            )
        if reward_fn is None and not dynamics.learn_reward:
            raise ValueError("The ensemble learns no reward (learn_reward=False): give the known reward as reward_fn.")
        self.dynamics = dynamics
        self.mode = mode
        self.member = member
        self.reward_fn = reward_fn
        self.termination_fn = termination_fn
        self.unscale_action = unscale_action
        self.hallucination_dim = hallucination_dim
        self.beta = beta
        self.nonfinite = 0  # predictions discarded for NaN/inf

    def in_mode(self, mode: str, member: int | None = None) -> "ModelEnv":
        """The same model, reward and termination stepped in another mode (counting its non-finite predictions apart)."""
        return ModelEnv(
            self.dynamics,
            mode,
            member,
            self.reward_fn,
            self.termination_fn,
            self.unscale_action,
            self.hallucination_dim,
            self.beta,
        )

    def draw_members(self, n: int) -> th.Tensor | None:
        """
        With ``mode="ensemble"``, one elite member for each of ``n`` trajectories, uniformly with
        replacement (the paper's Algorithm 2: a trajectory is rolled out in one sampled model, so
        that values estimate ``E_f[V^f_pi]``, not the value of the mixture MDP); ``None`` in the
        other modes (``"mixture"`` draws a member per row at every step instead).
        """
        return self._draw_elites(n) if self.mode == "ensemble" else None

    def _draw_elites(self, n: int) -> th.Tensor:
        elites = self.dynamics.elite_indices
        return elites[th.randint(len(elites), (n,), device=elites.device)]

    def step(self, obs: th.Tensor, actions: th.Tensor, members: th.Tensor | None = None) -> ModelTransition:
        """
        One transition of each row.

        :param obs: ``[n, obs_dim]`` states.
        :param actions: ``[n, action_dim (+ hallucination_dim)]`` learner-scale actions.
        :param members: With ``mode="ensemble"``, each row's member (:meth:`draw_members`);
            ``None`` draws a member per row for this step alone, as ``mode="mixture"`` always does.
        """
        real_actions = actions[:, : actions.shape[1] - self.hallucination_dim]
        hallucination = actions[:, real_actions.shape[1] :] if self.hallucination_dim else None
        next_obs, rewards, disagreement = self._predict(obs, real_actions, members, hallucination)
        return self._transition(obs, real_actions, next_obs, rewards, disagreement)

    def start_particles(self, obs: th.Tensor) -> th.Tensor:
        """``[P, n, obs_dim]`` particles at ``obs`` ``[n, obs_dim]``: one per elite member (``"ensemble"``), else one."""
        if self.mode == "ensemble":
            return obs.unsqueeze(0).expand(len(self.dynamics.elite_indices), -1, -1)
        return obs.unsqueeze(0)

    def step_particles(self, particles: th.Tensor, actions: th.Tensor) -> ModelTransition:
        """
        One step of every particle (:meth:`start_particles`) under the same actions: with
        ``mode="ensemble"`` every elite member propagates its own particles (PETS's "TS-inf"),
        the expectation over the ensemble of a whole trajectory at the cost of one batched
        forward pass; in the other modes the one particle is stepped as by :meth:`step`.

        :param particles: ``[P, n, obs_dim]`` states.
        :param actions: ``[n, action_dim]`` learner-scale actions, the same for every particle.
        :return: The transition, ``[P, n, ·]``.
        """
        if self.mode != "ensemble":
            step = self.step(particles[0], actions)
            return ModelTransition(*(x.unsqueeze(0) for x in step[:4]), step.disagreement)
        P, n, _ = particles.shape
        next_obs, rewards = self._predict_particles(particles, actions)
        flat_actions = actions.unsqueeze(0).expand(P, -1, -1).reshape(P * n, -1)
        flat = self._transition(
            particles.reshape(P * n, -1),
            flat_actions,
            next_obs.reshape(P * n, -1),
            None if rewards is None else rewards.reshape(P * n),
            next_obs.new_full((), math.nan),
        )
        return ModelTransition(*(x.reshape(P, n, *x.shape[1:]) for x in flat[:4]), flat.disagreement)

    def _transition(
        self,
        obs: th.Tensor,
        actions: th.Tensor,
        next_obs: th.Tensor,
        rewards: th.Tensor | None,
        disagreement: th.Tensor,
    ) -> ModelTransition:
        """The predicted next states with the known reward and termination, non-finite values counted and replaced."""
        env_actions = actions if self.unscale_action is None else self.unscale_action(actions)
        if self.reward_fn is not None:
            rewards = self.reward_fn(obs, env_actions, next_obs)
        assert rewards is not None  # learned where no reward_fn is given (checked at construction)
        if self.termination_fn is None:
            dones = th.zeros(obs.shape[0], dtype=th.bool, device=obs.device)
        else:
            dones = self.termination_fn(obs, env_actions, next_obs)
        finite = th.isfinite(next_obs).all(dim=1) & th.isfinite(rewards)
        self.nonfinite += int((~finite).sum())
        return ModelTransition(th.nan_to_num(next_obs), th.nan_to_num(rewards), dones, finite, disagreement)

    def _predict(
        self, obs: th.Tensor, actions: th.Tensor, members: th.Tensor | None, hallucination: th.Tensor | None
    ) -> tuple[th.Tensor, th.Tensor | None, th.Tensor]:
        """The next states ``[n, obs_dim]``, learned rewards (``None`` without) and the confidence-set width of one step."""
        model = self.dynamics
        all_mean, all_logvar = model(model.normalize_inputs(obs, actions))
        mean = all_mean[model.elite_indices]
        center = mean.mean(dim=0)
        disagreement = model.confidence_width(mean)
        batch = obs.shape[0]
        if self.mode == "mean":
            target = center
        elif self.mode == "optimistic":
            assert hallucination is not None  # hallucination_dim == obs_dim (checked at construction)
            _, std = model.moments(all_mean, None)  # HUCRL's epistemic sigma: the spread of the elites' means
            u = th.cat([hallucination, hallucination.new_zeros(batch, model.out_dim - model.obs_dim)], dim=1)
            target = center + self.beta * std * u
        else:
            if self.mode == "member":
                chosen = th.full((batch,), self.member, device=obs.device, dtype=th.long)  # type: ignore[arg-type]
            elif members is None:
                chosen = self._draw_elites(batch)
            else:
                chosen = th.as_tensor(members, device=obs.device)
                if chosen.shape != (batch,):
                    raise ValueError(f"mode='ensemble' needs one member per row, shape {(batch,)}, got {tuple(chosen.shape)}.")
            rows = th.arange(batch, device=obs.device)
            target = all_mean[chosen, rows]
            if all_logvar is not None:
                target = target + th.randn_like(target) * (0.5 * all_logvar[chosen, rows]).exp()
            target = self._calibrated(center, target)
        next_obs, rewards = model.decode(obs, target)
        return next_obs, rewards, th.nan_to_num(disagreement)

    def _predict_particles(self, particles: th.Tensor, actions: th.Tensor) -> tuple[th.Tensor, th.Tensor | None]:
        """Each elite member's next states ``[P, n, obs_dim]`` and learned rewards from its own particles."""
        model = self.dynamics
        elites = model.elite_indices
        # Every member runs in the one batched pass; the elites' rows are kept.
        full = particles.new_zeros(model.ensemble_size, *particles.shape[1:])
        full[elites] = particles
        full_actions = actions.expand(model.ensemble_size, -1, -1)
        mean, logvar = model(model.normalize_inputs(full, full_actions))
        target = mean if logvar is None else mean + th.randn_like(mean) * (0.5 * logvar).exp()
        if bool((model.calibration_scale != 1).any()):
            # The elites' mean at each particle's own state: every elite predicts every particle.
            inputs = model.normalize_inputs(full, full_actions).reshape(1, -1, model.obs_dim + model.action_dim)
            cross, _ = model(inputs.expand(model.ensemble_size, -1, -1))
            target = self._calibrated(cross[elites].mean(dim=0).reshape(mean.shape), target)
        next_obs, rewards = model.decode(full, target)
        return next_obs[elites], None if rewards is None else rewards[elites]

    def _calibrated(self, center: th.Tensor, prediction: th.Tensor) -> th.Tensor:
        # The calibration temperature scales a member's deviation from the elites' mean (for
        # deterministic members that deviation is all the uncertainty there is).
        return center + self.dynamics.calibration_scale * (prediction - center)


__all__ = ["MODES", "ModelEnv", "ModelTransition"]
