"""DCPU: Dual Conservative Policy Update (Zhang), a model-based off-policy algorithm for SB3."""

import inspect
import io
import pathlib
import time
from collections.abc import Iterable, Iterator
from contextlib import contextmanager
from typing import Any, ClassVar, TypeVar

import numpy as np
import torch as th
from gymnasium import spaces
from stable_baselines3.common.base_class import maybe_make_env
from stable_baselines3.common.buffers import ReplayBuffer
from stable_baselines3.common.callbacks import BaseCallback, CallbackList, ConvertCallback, EvalCallback
from stable_baselines3.common.noise import ActionNoise
from stable_baselines3.common.off_policy_algorithm import OffPolicyAlgorithm
from stable_baselines3.common.policies import BasePolicy
from stable_baselines3.common.preprocessing import get_action_dim, get_obs_shape
from stable_baselines3.common.save_util import load_from_zip_file, recursive_getattr
from stable_baselines3.common.type_aliases import GymEnv, MaybeCallback, ReplayBufferSamples, Schedule
from stable_baselines3.common.vec_env import VecEnv, is_vecenv_wrapped

from sb3_dcpu.config import Unsupported, validate_hyperparameters
from sb3_dcpu.configuration import (
    RENAMED,
    SETTINGS,
    configure,
    fits_in_background,
    from_flat_names,
    reject_renamed,
    runs_updates,
)
from sb3_dcpu.dynamics.background import BackgroundFit
from sb3_dcpu.dynamics.ensemble import DynamicsEnsemble
from sb3_dcpu.dynamics.model_env import ModelEnv
from sb3_dcpu.dynamics.reward import RewardFn
from sb3_dcpu.dynamics.termination import TerminationFn
from sb3_dcpu.dynamics.trainer import FitStats, ModelTrainer, fit_dtype
from sb3_dcpu.envs.finite import VecCheckFinite
from sb3_dcpu.guards import Snapshot
from sb3_dcpu.inner.base import InnerOptimizer, Procedure
from sb3_dcpu.inner.bptt import ConstrainedBPTT
from sb3_dcpu.inner.mpc import ConstrainedDistillation
from sb3_dcpu.inner.planning import ModelPredictiveControl
from sb3_dcpu.inner.ppo import ConstrainedPPO
from sb3_dcpu.inner.sac import ConstrainedSAC
from sb3_dcpu.persistence import atomic_write, read_model_zip, with_suffix
from sb3_dcpu.policies import DCPUPolicy, MlpPolicy
from sb3_dcpu.rollouts import ModelBuffer, RolloutLength, rollout_length_at
from sb3_dcpu.trust_regions import TrustRegion, TrustRegionSpec, make_trust_region

SelfDCPU = TypeVar("SelfDCPU", bound="DCPU")


def _env_name(env: VecEnv | None) -> str | None:
    """The task's ``EnvSpec.name``: ``None`` without env, or for an env without spec."""
    if env is None:
        return None
    spec = env.get_attr("spec", indices=[0])[0]
    return None if spec is None else spec.name


def _wrap_eval_envs_alike(callback: BaseCallback) -> None:
    """
    Give every ``EvalCallback`` among ``callback``'s the finite-value check DCPU puts on its
    training env: the evaluation then sees the same wrappers, and SB3 does not warn that the
    two envs differ.
    """
    if isinstance(callback, CallbackList):
        for child in callback.callbacks:
            _wrap_eval_envs_alike(child)
    elif isinstance(callback, EvalCallback) and not is_vecenv_wrapped(callback.eval_env, VecCheckFinite):
        callback.eval_env = VecCheckFinite(callback.eval_env)


class DCPU(OffPolicyAlgorithm):
    """
    Dual Conservative Policy Update (DCPU), Dyna style with SAC as the inner optimizer.

    Every ``train_freq`` real steps (one *iteration*) DCPU

    1. refits the dynamics ensemble on the real data (every ``model_train_freq`` steps),
    2. freezes the executed policy pi_{t-1},
    3. **locally greedy update** (paper eq. 8): starts q from pi_{t-1} and takes
       ``gradient_steps`` SAC steps under the *mean model* with
       ``KL(q || pi_{t-1}) <= eta1`` as a Lagrangian,
    4. **conservative exploration update** (eq. 9): starts pi from q_t and takes
       ``gradient_steps`` SAC steps on rollouts each rolled out in one randomly drawn elite
       member (the ensemble expectation ``E_f[V^f_pi]``, Algorithm 2), with ``KL(pi || q_t) <= eta2``,
    5. executes pi_t for the next iteration.

    Each SAC batch mixes ``real_ratio`` real transitions with model transitions from
    branched ``rollout_length``-step rollouts started at real states.

    Paper: Shenao Zhang, "Dual Conservative Policy Update for Efficient Model-Based
    Reinforcement Learning".

    :param policy: The policy model to use (``"MlpPolicy"`` or a :class:`DCPUPolicy` subclass).
    :param env: The environment to learn from (if registered in Gymnasium, can be str).
    :param learning_rate: Learning rate of the actors, critics and entropy coefficients
        (a float or a schedule of the progress remaining; 1e-3 as the paper's Table 1).
    :param buffer_size: Size of the real replay buffer.
    :param learning_starts: Real steps of uniformly random actions before learning starts.
    :param batch_size: Minibatch size of each SAC update.
    :param tau: Polyak coefficient of the target critics.
    :param gamma: Discount factor.
    :param train_freq: Length of one DCPU iteration: the policy update runs every
        ``train_freq`` steps (or ``(n, "episode")``).
    :param gradient_steps: SAC updates of *each* of the two procedures per iteration
        (``-1``: as many as real steps were collected).
    :param action_noise: Optional action noise added during real data collection.
    :param replay_buffer_class: Real replay buffer class (``None``: SB3's ``ReplayBuffer``).
    :param replay_buffer_kwargs: Keyword arguments of the replay buffer.
    :param optimize_memory_usage: SB3's memory-efficient replay buffer: only ``False``, since the
        model fits need the stored next observations.
    :param n_steps: SB3's n-step returns: only ``1``.
    :param ent_coef: Entropy coefficient of both procedures' soft objectives, with the SAC
        and the BPTT back ends (``"auto"`` to learn it, ``"auto_0.1"`` to learn it from 0.1, or
        a float; ``0`` gives BPTT the plain return of Algorithm 3).
    :param target_update_interval: Gradient steps between target-critic updates: only ``1``
        (SAC's default).
    :param target_entropy: Target entropy when learning it (``"auto"``: ``-dim(A)``).
    :param use_sde: gSDE, not supported (the trust regions need Gaussian actors): only ``False``,
        and ``sde_sample_freq=-1``, ``use_sde_at_warmup=False``.
    :param sde_sample_freq: See ``use_sde``.
    :param use_sde_at_warmup: See ``use_sde``.
    :param inner_optimizer: The model-free learner of each procedure: ``"sac"`` (off-policy,
        Dyna style, the default) or ``"ppo"`` (on-policy: ``rollout_length``-step imagined
        trajectories from real start states each iteration, PPO's clipped objective plus the
        same trust-region terms, a state-value function per procedure; ``gradient_steps``
        minibatch updates per procedure; real transitions are not mixed in, so ``real_ratio``
        does not apply, and longer rollouts than SAC's suit it), ``"bptt"`` (Algorithm 3: the
        return of ``inner_kwargs["horizon"]``-step rollouts through the differentiable ensemble plus a
        learned terminal value, back-propagated into the actor; ``gradient_steps`` steps per
        procedure, each on ``batch_size`` fresh real start states) or ``"mpc"`` (Algorithm 4,
        POPLIN-A: CEM over action sequences under the mean model for the locally greedy
        update and under the ensemble expectation for the conservative one, started from the
        policy's own actions; each procedure's policy is distilled from the plans of
        ``inner_kwargs["plan_states"]`` real states by behaviour cloning under its trust region,
        and the real env steps come from the planner when ``inner_kwargs["act_with_planner"]``).
    :param exploration: How the policy is updated on the model (the data collection and model
        learning are the same for all): ``"dcpu"`` (the dual conservative update, Algorithm 8),
        ``"greedy"`` (Algorithm 5: one unconstrained SAC update on rollouts whose transitions
        each come from an elite member drawn for that step, MBPO's sampler), or ``"psrl"`` (Algorithm 7, Thompson
        sampling: one elite member drawn per real episode, the policy optimized on that member's
        model data alone, unconstrained), or
        ``"ofu"`` (Algorithm 6, HUCRL's hallucinated optimism: the learner's actor gets
        ``obs_dim`` extra outputs ``u`` in [-1, 1] choosing the next state
        ``mu + ofu_beta * sigma * u`` inside the ensemble's confidence set; only the real
        action is executed, stored and returned by ``predict``; real transitions enter the
        critic with ``u = 0``; the entropy bonus and target cover the real action only).
    :param ofu_beta: Width beta of the confidence set of ``exploration="ofu"``.
    :param local_update: Ablation of ``"dcpu"``: ``False`` skips the locally greedy update
        (conservative update only, from pi_{t-1}).
    :param conservative_update: Ablation of ``"dcpu"``: ``False`` skips the conservative
        exploration update (locally greedy update only; q_t is executed).
    :param hand_on_critics: With both procedures, start each one's critic (its value network
        with the ppo and bptt back ends) and entropy coefficient from the previous procedure's,
        as its actor is: q_t's from pi_{t-1}'s, pi_t's from q_t's. ``False``: each procedure
        keeps its own across iterations.
    :param eta1: Trust region of the locally greedy update, ``KL(q || pi_{t-1}) <= eta1``:
        a float, ``"adaptive"``, ``"lin_<start>_<end>"``, a callable of the progress
        remaining, a :class:`~sb3_dcpu.trust_regions.TrustRegion`, or ``None`` (no constraint).
        ``"auto"``: 0.1 (the paper's value) when the update runs.
    :param eta2: Trust region of the conservative exploration update,
        ``KL(pi || q_t) <= eta2``; same forms as ``eta1``. ``"adaptive"`` is Corollary 1's
        total-variation bound ``eta2_alpha * omega`` (omega: the width of the confidence set,
        eq. 5, along the procedure's rollouts) as a KL threshold by Pinsker's inequality,
        ``2 * (eta2_alpha * omega)**2``. ``"auto"``: 0.1 when the update runs.
    :param eta2_alpha: Coefficient alpha of the adaptive threshold.
    :param dual_learning_rate: Adam learning rate of the (log) dual variables.
    :param kl_backtracks: Steps of the line search that hands each constrained procedure's
        policy on: along the line from its reference to where the updates took it, a bisection
        finds the largest step whose KL on the procedure's own model states is at most eta (so
        the bound holds and binds), and a step whose objective (SAC's surrogate, BPTT's model
        return, PPO's importance-weighted advantage; MPC has none) falls short of the reference's
        by more than 1.645 standard errors (a one-sided 5% test, the states clustered by rollout)
        is cut back by a second bisection to the largest fraction that passes (TRPO's
        acceptance rule read as a test).
        ``0``: the Lagrangian alone (the authors' code), which bounds the KL only on average.
        ``None``: 10.
    :param model_kwargs: Settings of the dynamics ensemble and its fits, by key (those left out
        at their defaults):

        - ``ensemble_size`` (5): number of members E.
        - ``num_elites`` (``None``: all): members used in rollouts, the best on the holdout.
        - ``hidden_sizes`` (``(200,) * 5``, the paper's): hidden widths of each member.
        - ``model_type`` (``"deterministic"``, the paper's): or ``"probabilistic"`` (PETS style).
        - ``learning_rate`` (1e-3): Adam learning rate of the ensemble.
        - ``weight_decay`` (1e-4): L2 penalty of the ensemble.
        - ``batch_size`` (256): minibatch size per member when fitting the ensemble.
        - ``max_epochs`` (``None``: until the holdout loss stops improving, MBPO's rule): epochs
          per fit at most; a fixed small number (the authors' code trains 20) underfits while data is scarce.
        - ``fit_steps`` (``None``: no budget): minibatch steps per fit at most, so that a fit costs
          the same at 100,000 transitions as at 10,000; early stopping still ends it sooner.
        - ``patience`` (5): epochs without a 1% holdout improvement before early stopping.
        - ``holdout_ratio`` (0.1): fraction of the real data held out for early stopping and elite
          selection, at most 5,000 transitions and none below 10 transitions, fixed per
          transition by its place in the replay buffer, so that warm-started members are never
          evaluated on data they trained on.
        - ``bootstrap`` (``True``): bootstrap each member's data (else each member sees all data in its own order).
        - ``calibrate`` (``False``): recalibrate the predictive std on the holdout after each fit
          (Kuleshov et al. 2018, a per-output temperature that scales each member's deviation from
          the ensemble mean in rollouts and the disagreement omega).
        - ``background`` (``"auto"``): fit in a worker thread while the policy procedures run, on a
          second core; each refit then puts in the fit started at the previous one (the model is
          one refit behind) and starts the next. A seed still gives one run. ``"auto"``: when the
          process may run on two cores or more (decided where the model runs, so a run pinned to
          one core, or loaded on a one-core machine, fits synchronously); ``False``: never.
        - ``fit_precision`` (``"auto"``): the dtype of the members' matrix products in the fit's
          training steps, ``"float32"`` or ``"bfloat16"`` (autocast; weights, holdout and
          predictions stay float32). ``"auto"``: bfloat16 where the device multiplies it natively
          (a CPU with AVX512-BF16 or AMX, a GPU that supports it), decided where the model runs.
    :param model_train_freq: Real steps between two fits of the ensemble.
    :param rollout_batch_size: Model rollouts started per procedure and iteration.
    :param rollout_length: Model rollout length: an int, or MBPO's linear schedule
        ``(start_step, end_step, min_length, max_length)`` over real steps.
    :param model_buffer_iterations: Iterations of model rollouts each model buffer retains.
    :param real_ratio: Fraction of real transitions in each SAC batch.
    :param inner_kwargs: Settings of the back end ``inner_optimizer``, by key (those left out at
        their defaults; a key of another back end is an error). ``"sac"`` has none. ``"ppo"``:

        - ``clip_range`` (0.2): PPO's clipping of the probability ratio.
        - ``gae_lambda`` (0.95): GAE's lambda for PPO's advantages.
        - ``ent_coef`` (0.0): PPO's entropy bonus.
        - ``vf_coef`` (0.5): weight of PPO's value loss.
        - ``max_grad_norm`` (0.5): gradient-norm clipping of PPO's updates.

        ``"bptt"``:

        - ``horizon`` (5): rollout length through the model (short keeps its gradients stable).
        - ``max_grad_norm`` (1.0): gradient-norm clipping of the actor and value updates.

        ``"mpc"``:

        - ``horizon`` (15): planning horizon.
        - ``population`` (100): candidate action sequences per CEM round.
        - ``elites`` (10): sequences CEM refits its Gaussian to.
        - ``iterations`` (3): CEM rounds per plan.
        - ``init_std`` (``None``: 0.5 for actions, 3.0 for parameters, as a trained actor's saturated
          tanh hardly moves under smaller perturbations; benchmarks page, "POPLIN-P's perturbations
          against a saturating actor"): initial std of
          CEM's Gaussian around the policy's actions (action scale [-1, 1]), or with
          ``search_space="parameters"`` of the perturbation of the actor's head bias in pre-tanh
          units (its weights get ``init_std / sqrt(latent_dim)``).
        - ``search_space`` (``"actions"``): what CEM searches, action sequences starting at the
          policy's (POPLIN-A) or ``"parameters"``, perturbations of the actor's last layer, each
          decoded into that perturbed policy's actions along its model rollout (POPLIN-P).
        - ``plan_states`` (32): real start states planned from per procedure and iteration,
          whose plans the policy is distilled from.
        - ``act_with_planner`` (``True``): whether the real env steps of ``learn`` come from the
          planner (else from the distilled policy); the trust regions bound the distilled policy
          the planner starts from, not the planner. ``predict(..., use_planner=True)`` plans
          outside ``learn``; by default ``predict`` uses the distilled policy.
    :param max_divergences: A non-finite loss in a model fit or a policy update restores that
        part's last good weights and training goes on (logged as ``train/divergences``); this
        many in a row raise a ``RuntimeError``.
    :param reward_fn: Known reward ``(obs, action, next_obs) -> reward`` on batched torch
        tensors (env actions); when given the ensemble learns only the dynamics. ``"auto"``: the
        exact reward of a gymnasium task where there is one (:mod:`sb3_dcpu.dynamics.reward`:
        Pendulum, InvertedPendulum, Pusher, Reacher, MountainCarContinuous and the
        ``sb3_dcpu`` tasks built on them), else learned.
    :param termination_fn: Known termination ``(obs, action, next_obs) -> bool`` on batched
        tensors; ``"auto"`` picks the one of a standard MuJoCo task from the env id
        (Hopper, Walker2d, Ant, Humanoid, InvertedPendulum, InvertedDoublePendulum),
        ``None`` means model rollouts never terminate.
    :param stats_window_size: Window size for the rollout logging.
    :param tensorboard_log: The log location for tensorboard (if None, no logging).
    :param policy_kwargs: Additional arguments for the policy (``net_arch``, ``n_critics``, ...).
    :param verbose: Verbosity level: 0 none, 1 info, 2 debug.
    :param seed: Seed for the pseudo random generators.
    :param device: Device (cpu, cuda, ...) on which the code runs; ``"auto"`` picks CUDA if available.
    :param _init_setup_model: Whether or not to build the networks at the creation of the instance.
    """

    policy_aliases: ClassVar[dict[str, type[BasePolicy]]] = {"MlpPolicy": MlpPolicy}
    policy: DCPUPolicy
    replay_buffer: ReplayBuffer

    def __init__(
        self,
        policy: str | type[DCPUPolicy],
        env: GymEnv | str,
        learning_rate: float | Schedule = 1e-3,
        buffer_size: int = 1_000_000,
        learning_starts: int = 250,
        batch_size: int = 256,
        tau: float = 0.005,
        gamma: float = 0.99,
        train_freq: int | tuple[int, str] = 25,
        gradient_steps: int = 100,
        action_noise: ActionNoise | None = None,
        replay_buffer_class: type[ReplayBuffer] | None = None,
        replay_buffer_kwargs: dict[str, Any] | None = None,
        optimize_memory_usage: bool = False,
        n_steps: int = 1,
        ent_coef: str | float = "auto",
        target_update_interval: int = 1,
        target_entropy: str | float = "auto",
        use_sde: bool = False,
        sde_sample_freq: int = -1,
        use_sde_at_warmup: bool = False,
        inner_optimizer: str = "sac",
        exploration: str = "dcpu",
        ofu_beta: float = 1.0,
        local_update: bool = True,
        conservative_update: bool = True,
        hand_on_critics: bool = True,
        eta1: TrustRegionSpec = "auto",
        eta2: TrustRegionSpec = "auto",
        eta2_alpha: float = 1.0,
        dual_learning_rate: float = 3e-3,
        kl_backtracks: int | None = None,
        model_kwargs: dict[str, Any] | None = None,
        model_train_freq: int = 250,
        rollout_batch_size: int = 1000,
        rollout_length: RolloutLength = 1,
        model_buffer_iterations: int = 10,
        real_ratio: float = 0.1,
        inner_kwargs: dict[str, Any] | None = None,
        max_divergences: int = 10,
        reward_fn: RewardFn | str | None = None,
        termination_fn: TerminationFn | str | None = "auto",
        stats_window_size: int = 100,
        tensorboard_log: str | None = None,
        policy_kwargs: dict[str, Any] | None = None,
        verbose: int = 0,
        seed: int | None = None,
        device: th.device | str = "auto",
        _init_setup_model: bool = True,
    ) -> None:
        params = dict(locals())
        validate_hyperparameters(params)  # before any work: the env is not even made yet
        if env is None and _init_setup_model:
            raise ValueError("env=None is invalid here: the networks are built for an env's spaces. Give an env or its id.")
        if isinstance(train_freq, list):  # a YAML file's [n, "episode"]; SB3 takes a tuple
            train_freq = tuple(train_freq)  # type: ignore[assignment]
        super().__init__(
            policy,
            env,
            learning_rate,
            buffer_size,
            learning_starts,
            batch_size,
            tau,
            gamma,
            train_freq,
            gradient_steps,
            action_noise,
            replay_buffer_class=replay_buffer_class,
            replay_buffer_kwargs=replay_buffer_kwargs,
            policy_kwargs=policy_kwargs,
            stats_window_size=stats_window_size,
            tensorboard_log=tensorboard_log,
            verbose=verbose,
            device=device,
            seed=seed,
            sde_support=False,
            supported_action_spaces=None,  # checked below, with a message that says what is supported
            support_multi_env=True,
        )
        # "auto" and None resolved, the settings checked together, model_kwargs and inner_kwargs completed.
        self.__dict__.update(configure(params, _env_name(self.env), getattr(self, "action_space", None)))
        # Training state that is saved with the model (plain attributes).
        self.rollout_disagreement: float | None = None
        self._last_model_fit_step: int | None = None
        self.divergences = 0
        # Divergences in a row of each part (the model fit, each policy procedure): one part's
        # success must not hide another that never updates.
        self._divergence_streaks: dict[str, int] = {}
        # Seconds spent in each part of the iterations so far (model_fit, <procedure>_rollouts, <procedure>_updates, ...).
        self.timings: dict[str, float] = {}
        self.planner_steps = 0  # env steps acted by the mpc planner
        # PSRL's member for the current real episode (None: draw one at the next iteration).
        self.psrl_member: int | None = None
        if _init_setup_model:
            self._setup_model()

    @property
    def _runs_conservative_update(self) -> bool:
        return runs_updates(self.exploration, self.local_update, self.conservative_update)[1]

    @staticmethod
    def _wrap_env(env: GymEnv | str, verbose: int = 0, monitor_wrapper: bool = True) -> VecEnv:
        # Every env given to DCPU (construction, set_env, load) passes here first, before SB3's
        # own checks and before any model is built: reject unsupported spaces with a clear error.
        # An env id, as the constructor takes (SB3's load and set_env would not).
        env = maybe_make_env(env, verbose)
        vec_env = OffPolicyAlgorithm._wrap_env(env, verbose, monitor_wrapper)
        DCPU._check_spaces(vec_env.observation_space, vec_env.action_space)
        if not is_vecenv_wrapped(vec_env, VecCheckFinite):
            vec_env = VecCheckFinite(vec_env)
        return vec_env

    @staticmethod
    def _check_spaces(observation_space: spaces.Space, action_space: spaces.Space) -> None:
        if not (isinstance(observation_space, spaces.Box) and len(observation_space.shape) == 1):
            raise Unsupported(
                f"DCPU supports only 1-D Box observation spaces, got {observation_space}. "
                "Flatten the observations (gymnasium.wrappers.FlattenObservation) or use a state-based env."
            )
        if not (isinstance(action_space, spaces.Box) and len(action_space.shape) == 1):
            raise Unsupported(
                f"DCPU supports only 1-D Box (continuous) action spaces, got {action_space}. "
                "Use a continuous-control env, or SB3's DQN/PPO for discrete actions."
            )
        if not (np.isfinite(action_space.low).all() and np.isfinite(action_space.high).all()):
            # The squashed actors act in [-1, 1], rescaled to [low, high]: an infinite bound has no scale.
            raise Unsupported(
                f"DCPU needs finite action bounds, got low={action_space.low}, high={action_space.high}. "
                "Declare the range the env's actions may take (a gymnasium.ActionWrapper with a bounded Box action_space)."
            )

    # ------------------------------------------------------------------ model set-up
    def _setup_model(self) -> None:
        obs_dim = int(self.observation_space.shape[0])  # type: ignore[index]
        if self.exploration == "ofu":
            self.policy_kwargs = {**self.policy_kwargs, "hallucination_dim": obs_dim}
        if self.inner_optimizer in ("ppo", "bptt"):
            self.policy_kwargs = {**self.policy_kwargs, "value_functions": True}
        super()._setup_model()
        self._create_aliases()
        action_dim = int(self.action_space.shape[0])  # type: ignore[index]
        model = self.model_kwargs
        self.dynamics = DynamicsEnsemble(
            obs_dim,
            action_dim,
            ensemble_size=model["ensemble_size"],
            num_elites=model["num_elites"],
            hidden_sizes=model["hidden_sizes"],
            model_type=model["model_type"],
            learn_reward=self.reward_fn is None,
        ).to(self.device)
        self.model_trainer = ModelTrainer(
            self.dynamics,
            learning_rate=model["learning_rate"],
            weight_decay=model["weight_decay"],
            batch_size=model["batch_size"],
            max_epochs=model["max_epochs"],
            max_steps=model["fit_steps"],
            patience=model["patience"],
            holdout_ratio=model["holdout_ratio"],
            bootstrap=model["bootstrap"],
            calibrate=model["calibrate"],
            dtype=fit_dtype(model["fit_precision"], self.device),
        )
        self._background_fit = BackgroundFit()
        # Decided once per process, on the machine that runs the model (a loaded zip too).
        self._fits_in_background = fits_in_background(model["background"])

        self.local_trust_region = make_trust_region(self.eta1, "eta1", self.eta2_alpha)
        self.conservative_trust_region = make_trust_region(self.eta2, "eta2", self.eta2_alpha)
        # greedy, psrl and ofu log their single update under their own name; the KL to
        # pi_{t-1} of their unconstrained update is only logged (how far one iteration moves).
        update_name = "conservative" if self.exploration == "dcpu" else self.exploration
        self.local_trust_region.setup("local", self.device, self.dual_learning_rate)
        self.conservative_trust_region.setup(update_name, self.device, self.dual_learning_rate)

        # The planner of the mpc back end (its learners distil it; predict and learn can act with it).
        self.planner: ModelPredictiveControl | None = None
        if self.inner_optimizer == "mpc":
            mpc = self.inner_kwargs
            self.planner = ModelPredictiveControl(
                horizon=mpc["horizon"],
                population=mpc["population"],
                elites=mpc["elites"],
                iterations=mpc["iterations"],
                init_std=mpc["init_std"],
                search_space=mpc["search_space"],
                gamma=self.gamma,
            )
        policy = self.policy
        conservative_reference = policy.actor_q if self.exploration == "dcpu" else policy.actor_prev
        self.local_learner = self._make_learner("local", policy.actor_q, policy.actor_prev, self.local_trust_region, True)
        self.conservative_learner = self._make_learner(
            update_name, policy.actor, conservative_reference, self.conservative_trust_region, False
        )
        self._planning_in_learn = False
        low = th.as_tensor(self.action_space.low, dtype=th.float32, device=self.device)  # type: ignore[attr-defined]
        high = th.as_tensor(self.action_space.high, dtype=th.float32, device=self.device)  # type: ignore[attr-defined]
        self._action_low, self._action_high = low, high

    def _make_learner(self, name: str, actor: Any, reference: Any, trust_region: TrustRegion, local: bool) -> InnerOptimizer:
        """
        The back end's learner of one procedure: ``local`` is the locally greedy update's (the
        ``*_q`` networks), else the conservative one's (the executed policy's networks).
        """
        policy = self.policy
        # The env's action: OFU's policies also output a hallucinated control, which no entropy covers.
        action_dim = int(self.action_space.shape[0])  # type: ignore[index]
        # SAC and BPTT both maximize a soft return, with one entropy coefficient per procedure.
        entropy: dict[str, Any] = dict(
            target_entropy=self.target_entropy, ent_coef=self.ent_coef, learning_rate=self.lr_schedule(1), device=self.device
        )
        if self.inner_optimizer == "sac":
            obs_dim = int(self.observation_space.shape[0])  # type: ignore[index]
            # Sized for the length now; each procedure resizes it to the length of its iteration.
            buffer = ModelBuffer(self._model_buffer_capacity(), obs_dim, action_dim + policy.hallucination_dim, self.device)
            critic, target = (policy.critic_q, policy.critic_q_target) if local else (policy.critic, policy.critic_target)
            return ConstrainedSAC(
                name, actor, reference, critic, target, trust_region, gamma=self.gamma, tau=self.tau, buffer=buffer,
                real_ratio=self.real_ratio, hallucination_dim=policy.hallucination_dim, entropy_dims=action_dim, **entropy,
            )  # fmt: skip
        if self.inner_optimizer == "mpc":
            assert self.planner is not None
            plan_states = self.inner_kwargs["plan_states"]
            return ConstrainedDistillation(name, actor, reference, trust_region, self.planner, plan_states)
        value = policy.value_q if local else policy.value
        # The bptt and ppo entries of inner_kwargs are their learners' keyword arguments.
        if self.inner_optimizer == "bptt":
            return ConstrainedBPTT(
                name, actor, reference, value, trust_region, gamma=self.gamma, **self.inner_kwargs, **entropy
            )
        return ConstrainedPPO(
            name, actor, reference, value, trust_region, gamma=self.gamma, entropy_dims=action_dim, **self.inner_kwargs
        )

    @property
    def local_buffer(self) -> ModelBuffer | None:
        """The locally greedy update's model buffer (``None`` but with the SAC back end, which keeps one)."""
        return getattr(self.local_learner, "buffer", None)

    @property
    def conservative_buffer(self) -> ModelBuffer | None:
        """The conservative exploration update's model buffer (``None`` but with the SAC back end)."""
        return getattr(self.conservative_learner, "buffer", None)

    def _create_aliases(self) -> None:
        self.actor = self.policy.actor
        self.critic = self.policy.critic
        self.critic_target = self.policy.critic_target

    def _excluded_save_params(self) -> list[str]:
        return [
            *super()._excluded_save_params(),
            "actor",
            "critic",
            "critic_target",
            "dynamics",
            "model_trainer",
            "_background_fit",
            "_fits_in_background",
            "local_trust_region",
            "conservative_trust_region",
            "local_learner",
            "conservative_learner",
            "planner",
            "_action_low",
            "_action_high",
        ]

    def _get_torch_save_params(self) -> tuple[list[str], list[str]]:
        state_dicts = [
            "policy",
            "policy.actor.optimizer",
            "policy.critic.optimizer",
            "policy.actor_q.optimizer",
            "policy.critic_q.optimizer",
            "dynamics",
            "model_trainer.optimizer",
        ]
        # The ensemble's integer state is kept out of its state dict (SB3 assumes floats there).
        variables: list[str] = ["dynamics.elite_indices", "dynamics.fitted"]
        if self.inner_optimizer in ("ppo", "bptt"):
            state_dicts += ["policy.value.optimizer", "policy.value_q.optimizer"]
        for name in ("local_learner", "conservative_learner"):
            if getattr(getattr(self, name), "ent_coef_optimizer", None) is not None:
                state_dicts.append(f"{name}.ent_coef_optimizer")
                variables.append(f"{name}.log_ent_coef")
        for name in ("local_trust_region", "conservative_trust_region"):
            if getattr(self, name).dual_optimizer is not None:
                state_dicts.append(f"{name}.dual_optimizer")
                variables.append(f"{name}.log_lambda")
        return state_dicts, variables

    # ------------------------------------------------------------------ learning
    def _setup_learn(
        self,
        total_timesteps: int,
        callback: MaybeCallback = None,
        reset_num_timesteps: bool = True,
        tb_log_name: str = "run",
        progress_bar: bool = False,
    ) -> tuple[int, BaseCallback]:
        if self._vec_normalize_env is not None:
            raise ValueError(
                "DCPU does not support VecNormalize: its dynamics model normalizes its own inputs and targets. "
                "Train on the unwrapped VecEnv (rl-zoo: normalize: false)."
            )
        if reset_num_timesteps:  # the step count restarts at 0: a fit made at an older count is due now
            self._last_model_fit_step = None
        return super()._setup_learn(total_timesteps, callback, reset_num_timesteps, tb_log_name, progress_bar)

    def _init_callback(self, callback: MaybeCallback, progress_bar: bool = False) -> BaseCallback:
        # The trust regions are callbacks: they see every hook of the run, after the user's.
        if isinstance(callback, list):
            callback = CallbackList(callback)
        if not isinstance(callback, BaseCallback):
            callback = ConvertCallback(callback)
        callbacks = CallbackList([callback, self.local_trust_region, self.conservative_trust_region])
        _wrap_eval_envs_alike(callbacks)  # before SB3 inits them: EvalCallback compares the env types then
        return super()._init_callback(callbacks, progress_bar)

    def learn(
        self: SelfDCPU,
        total_timesteps: int,
        callback: MaybeCallback = None,
        log_interval: int = 4,
        tb_log_name: str = "DCPU",
        reset_num_timesteps: bool = True,
        progress_bar: bool = False,
    ) -> SelfDCPU:
        return super().learn(
            total_timesteps=total_timesteps,
            callback=callback,
            log_interval=log_interval,
            tb_log_name=tb_log_name,
            reset_num_timesteps=reset_num_timesteps,
            progress_bar=progress_bar,
        )

    def _sample_action(
        self, learning_starts: int, action_noise: ActionNoise | None = None, n_envs: int = 1
    ) -> tuple[np.ndarray, np.ndarray]:
        # The mpc back end collects its real data with the planner (POPLIN's data collection).
        self._planning_in_learn = self.inner_optimizer == "mpc" and self.inner_kwargs["act_with_planner"]
        try:
            return super()._sample_action(learning_starts, action_noise, n_envs)
        finally:
            self._planning_in_learn = False

    def predict(
        self,
        observation: np.ndarray | dict[str, np.ndarray],
        state: tuple[np.ndarray, ...] | None = None,
        episode_start: np.ndarray | None = None,
        deterministic: bool = False,
        use_planner: bool | None = None,
    ) -> tuple[np.ndarray, tuple[np.ndarray, ...] | None]:
        """
        SB3's ``predict``; with ``inner_optimizer="mpc"`` it can also plan.

        :param use_planner: ``True``: the planner's first action (CEM under the ensemble
            expectation, started from the policy's actions); ``False``: the distilled policy's.
            ``None`` (default): the policy, except for ``learn``'s own env steps when
            ``inner_kwargs["act_with_planner"]`` (the planner's cost per step is then logged as
            ``mpc/planner_ms_per_step``).
        """
        planning = self._planning_in_learn if use_planner is None else use_planner
        if planning and self.inner_optimizer != "mpc":
            raise ValueError(f"use_planner=True needs inner_optimizer='mpc'; this model uses {self.inner_optimizer!r}.")
        if not planning or not bool(self.dynamics.fitted):
            if use_planner:
                raise ValueError("use_planner=True needs a fitted dynamics model: call learn() first.")
            return super().predict(observation, state, episode_start, deterministic)
        self.policy.set_training_mode(False)
        obs_tensor, vectorized = self.policy.obs_to_tensor(observation)
        assert isinstance(obs_tensor, th.Tensor)  # DCPU accepts only Box observations
        assert self.planner is not None  # inner_optimizer="mpc", checked above
        with self._timed("planner"):
            plan = self.planner.plan(self.policy.actor, obs_tensor.float(), self._model_env("ensemble"))
        self.planner_steps += plan.actions.shape[0]
        actions = self.policy.unscale_action(plan.actions[:, 0].cpu().numpy())
        actions = np.clip(actions, self.action_space.low, self.action_space.high)  # type: ignore[attr-defined]
        return (actions if vectorized else actions.squeeze(axis=0)), state

    @classmethod
    def load(  # type: ignore[override]
        cls: type[SelfDCPU],
        path: str | pathlib.Path | io.BufferedIOBase,
        env: GymEnv | None = None,
        device: th.device | str = "auto",
        custom_objects: dict[str, Any] | None = None,
        print_system_info: bool = False,
        force_reset: bool = True,
        **kwargs: Any,
    ) -> SelfDCPU:
        """
        SB3's ``load``, after checking that ``path`` is a complete model zip and that its
        hyperparameters (with ``kwargs`` overriding them) are valid, and configuring them as the
        constructor does, before any network is built.

        ``kwargs`` that are ``model_kwargs`` or ``inner_kwargs`` change the stored dicts' entries
        they name, the others stay. A zip saved with the old flat names (before ``model_kwargs``
        and ``inner_kwargs``) loads as the same model.
        """
        reject_renamed(kwargs, "DCPU.load's keyword arguments")
        source = pathlib.Path(path) if isinstance(path, str | pathlib.Path) else path
        stored = from_flat_names(read_model_zip(source, custom_objects, DCPUPolicy))
        # A setting the zip lacks (saved before it existed) keeps its default, as in SB3's load.
        signature = inspect.signature(DCPU.__init__).parameters
        params = {**{name: signature[name].default for name in SETTINGS}, **stored, **kwargs}
        for name in ("model_kwargs", "inner_kwargs"):
            params[name] = {**(stored.get(name) or {}), **(kwargs.get(name) or {})}
        # load's own env and device are checked by the constructor's rules too (neither is stored).
        validate_hyperparameters({**params, "env": env, "device": device})
        if env is not None:  # wrapped here to read its task; SB3's load keeps a wrapped env as it is
            env = cls._wrap_env(env, params["verbose"])
        settings = configure(params, _env_name(env), params["action_space"])
        model = super().load(path, env, device, custom_objects, print_system_info, force_reset, **{**kwargs, **settings})
        for name in RENAMED.keys() & vars(model).keys():  # SB3's load set a flat-name zip's old names too
            delattr(model, name)
        return model

    def save(
        self,
        path: str | pathlib.Path | io.BufferedIOBase,
        exclude: Iterable[str] | None = None,
        include: Iterable[str] | None = None,
    ) -> None:
        """SB3's ``save``, written to a temporary file and renamed into place (atomic)."""
        if isinstance(path, io.BufferedIOBase):
            super().save(path, exclude, include)
        else:
            atomic_write(with_suffix(path, ".zip"), lambda tmp: super(DCPU, self).save(tmp, exclude, include))

    def set_parameters(
        self,
        load_path_or_dict: str | dict[str, dict],
        exact_match: bool = True,
        device: th.device | str = "auto",
    ) -> None:
        """
        SB3's ``set_parameters``, all or nothing: if any of the parameters does not fit (a missing
        or unknown name, a shape), every network and optimizer is left as it was, and SB3's error
        is raised.

        As with SB3's SAC, the parameters are the state dicts of the networks and optimizers: the
        learned entropy coefficients (``log_ent_coef``) and dual variables (``log_lambda``) are not
        among them; ``save`` and ``load`` keep them (as ``pytorch_variables``).
        """
        if not isinstance(load_path_or_dict, dict):  # read here, so that older zips are converted too
            _, load_path_or_dict, _ = load_from_zip_file(load_path_or_dict, load_data=False, device=device)
        legacy: dict[str, th.Tensor] = {}
        if "dynamics" in load_path_or_dict:
            # Zips of sb3-dcpu 0.1.0 kept the ensemble's integer state in its state dict.
            dynamics = dict(load_path_or_dict["dynamics"])
            legacy = {name: dynamics.pop(name) for name in ("elite_indices", "fitted") if name in dynamics}
            load_path_or_dict = {**load_path_or_dict, "dynamics": dynamics}
        if "dynamics.optimizer" in load_path_or_dict:
            # Older zips (0.1.0) name the model's optimizer after the ensemble, which held it then.
            load_path_or_dict = {**load_path_or_dict}
            load_path_or_dict["model_trainer.optimizer"] = load_path_or_dict.pop("dynamics.optimizer")
        snapshot = Snapshot([recursive_getattr(self, name) for name in self._get_torch_save_params()[0]])
        try:
            super().set_parameters(load_path_or_dict, exact_match, device)
        except Exception:  # SB3's own errors (torch's RuntimeError for a missing key, ...), after the rollback
            snapshot.restore()
            raise
        for name, value in legacy.items():
            getattr(self.dynamics, name).copy_(value)
        self._background_fit.reset()  # a fit running on the old weights would overwrite the loaded ones

    def save_replay_buffer(self, path: str | pathlib.Path | io.BufferedIOBase) -> None:
        """SB3's ``save_replay_buffer``, written to a temporary file and renamed into place (atomic)."""
        if isinstance(path, io.BufferedIOBase):
            super().save_replay_buffer(path)
        else:
            atomic_write(with_suffix(path, ".pkl"), lambda tmp: super(DCPU, self).save_replay_buffer(tmp))

    def load_replay_buffer(self, path: str | pathlib.Path | io.BufferedIOBase, truncate_last_traj: bool = True) -> None:
        """
        SB3's ``load_replay_buffer``, after checking that the file holds a replay buffer of this
        model's spaces and number of envs; on any mismatch the current buffer stays in place.
        """
        current = self.replay_buffer
        try:
            super().load_replay_buffer(path, truncate_last_traj)
        except Exception as error:
            self.replay_buffer = current
            raise ValueError(f"{path} is not a readable replay buffer ({error!r}); the current buffer is kept.") from error
        loaded = self.replay_buffer
        problems = []
        # Against the model's spaces, not the current buffer: SB3 allows model.replay_buffer = None.
        obs_shape, action_dim = get_obs_shape(self.observation_space), get_action_dim(self.action_space)
        if loaded.obs_shape != obs_shape:
            problems.append(f"observation shape {loaded.obs_shape} != {obs_shape}")
        if loaded.action_dim != action_dim:
            problems.append(f"action size {loaded.action_dim} != {action_dim}")
        if loaded.n_envs != self.n_envs:
            problems.append(f"n_envs {loaded.n_envs} != {self.n_envs}")
        if problems:
            self.replay_buffer = current
            raise ValueError(
                f"The replay buffer in {path} does not fit this model ({'; '.join(problems)}); the current buffer is kept. "
                "Load the buffer saved with this model's env."
            )

    def _real_transitions(self) -> tuple[th.Tensor, th.Tensor, th.Tensor, th.Tensor]:
        """All real transitions of the replay buffer, flattened over envs (in the order of their places in it)."""
        rb = self.replay_buffer
        n = rb.buffer_size if rb.full else rb.pos

        def flat(array: np.ndarray) -> th.Tensor:
            return th.as_tensor(array[:n].reshape(n * rb.n_envs, -1), dtype=th.float32, device=self.device)

        return flat(rb.observations), flat(rb.actions), flat(rb.next_observations), flat(rb.rewards).reshape(-1)

    @contextmanager
    def _timed(self, part: str) -> Iterator[None]:
        """Wall-clock seconds of one part of an iteration: logged as ``time/<part>_s`` and summed in ``timings``."""
        start = time.perf_counter()
        yield
        seconds = time.perf_counter() - start
        self.timings[part] = self.timings.get(part, 0.0) + seconds
        if hasattr(self, "_logger"):  # a loaded model planning in predict() has none before learn()
            self.logger.record(f"time/{part}_s", seconds)

    def _fit_dynamics(self, background: bool = False) -> None:
        """
        Refit the ensemble on all real data, or with ``background``, collect the fit started at
        the previous refit (one refit behind) and start the next one in the worker thread.
        """
        with self._timed("model_fit"):
            stats = self._background_fit.collect(self.model_trainer) if background else None
            transitions = self._real_transitions()
            # Held out by their places in the replay buffer: the same transitions at every fit.
            holdout = self.model_trainer.indexed_holdout(len(transitions[0]), self.device)
            if background:
                self._background_fit.submit(self.model_trainer, *transitions, holdout=holdout)
            else:
                stats = self.model_trainer.fit(*transitions, holdout=holdout)
        self._last_model_fit_step = self.num_timesteps
        if stats is not None:
            self._log_fit(stats)

    def _log_fit(self, stats: FitStats) -> None:
        self._record_divergence("the dynamics model fit", stats.diverged)
        self.logger.record("model/dropped_nonfinite", stats.dropped_nonfinite)
        self.logger.record("model/train_loss", stats.train_loss)
        self.logger.record("model/holdout_loss", stats.holdout_loss)
        self.logger.record("model/epochs", stats.epochs)
        self.logger.record("model/steps", stats.steps)
        self.logger.record("model/fit_seconds", stats.seconds)
        self.logger.record("model/n_train", stats.n_train)
        if stats.calibration_error_after is not None:
            self.logger.record("model/calibration_error_before", stats.calibration_error_before)
            self.logger.record("model/calibration_error_after", stats.calibration_error_after)

    def _unscale_action(self, actions: th.Tensor) -> th.Tensor:
        return self._action_low + 0.5 * (actions + 1.0) * (self._action_high - self._action_low)

    def _model_env(self, mode: str, member: int | None = None) -> ModelEnv:
        """The dynamics ensemble with the task's reward and termination, stepped in ``mode``."""
        return ModelEnv(
            self.dynamics,
            mode=mode,
            member=member,
            reward_fn=self.reward_fn,  # type: ignore[arg-type]
            termination_fn=self.termination_fn,  # type: ignore[arg-type]
            unscale_action=self._unscale_action,
            hallucination_dim=self.policy.hallucination_dim,
            beta=self.ofu_beta,
        )

    def _model_buffer_capacity(self) -> int:
        """The transitions a model buffer holds now: ``model_buffer_iterations`` iterations of rollouts at today's length."""
        length = rollout_length_at(self.rollout_length, self.num_timesteps)
        return self.rollout_batch_size * length * self.model_buffer_iterations

    def _improve(
        self, learner: InnerOptimizer, mode: str, gradient_steps: int, batch_size: int, member: int | None = None
    ) -> float:
        """
        One procedure: the learner's own model data and updates, then its policy handed on
        through the trust region, measured on the procedure's own states.

        :return: The width of the ensemble's confidence set along the procedure's rollouts (omega).
        """
        model_env = self._model_env(mode, member)
        procedure = Procedure(
            model_env,
            self._sample_real,
            self.rollout_batch_size,
            rollout_length_at(self.rollout_length, self.num_timesteps),
            self._model_buffer_capacity(),
            gradient_steps,
            batch_size,
            self.logger,
            self._timed,
        )
        outcome = learner.improve(procedure)
        diverged, own_states, omega = outcome.diverged, outcome.states, outcome.omega
        self._record_divergence(f"the {learner.name} policy update", diverged)
        if self.kl_backtracks and not diverged and len(own_states):
            with self._timed(f"{learner.name}_trust_region"):
                handed_on = learner.enforce_trust_region(own_states, self.kl_backtracks, outcome.rollout_ids)
            self.logger.record(f"{learner.name}/kl_final", handed_on.kl)
            self.logger.record(f"{learner.name}/step_fraction", handed_on.fraction)
            self.logger.record(f"{learner.name}/tr_active", int(handed_on.active))
            self.logger.record(f"{learner.name}/improvement", handed_on.improvement)
            self.logger.record(f"{learner.name}/improvement_se", handed_on.improvement_se)
        if model_env.nonfinite:
            self.logger.record("model/nonfinite_predictions", model_env.nonfinite)
        return omega

    def _record_divergence(self, part: str, diverged: bool) -> None:
        """Count divergences (the part already restored its last good weights); raise if they persist."""
        if not diverged:
            self._divergence_streaks[part] = 0
            return
        streak = self._divergence_streaks[part] = self._divergence_streaks.get(part, 0) + 1
        self.divergences += 1
        self.logger.record("train/divergences", self.divergences)
        if self.verbose >= 1:
            print(f"DCPU: a non-finite loss in {part} at step {self.num_timesteps}; restored its last good weights.")
        if streak >= self.max_divergences:
            raise RuntimeError(
                f"DCPU diverged {streak} times in a row in {part} (last at step {self.num_timesteps}); "
                "the weights are the last good ones, so the model can be saved. Check the data for NaN/inf and lower "
                "learning_rate or model_kwargs['learning_rate'], or raise max_divergences."
            )

    def _sample_real(self, n: int) -> ReplayBufferSamples:
        """Real transitions in float32, whatever the observation dtype (MuJoCo's are float64)."""
        batch = self.replay_buffer.sample(n)
        return batch._replace(observations=batch.observations.float(), next_observations=batch.next_observations.float())

    def _psrl_draw(self) -> int:
        """
        PSRL's Thompson sampling (Osband et al. 2013): one elite member, a sample of the
        posterior over models, drawn at the first iteration of each real episode (of the first
        env) and kept for all of that episode's iterations. The policy learns from that member's
        model data alone: the model buffer is emptied at each draw.
        """
        if self.psrl_member is None:
            elites = self.dynamics.elite_indices.cpu().numpy()
            self.psrl_member = int(elites[np.random.randint(len(elites))])
            self.conservative_learner.forget()
        self.logger.record("psrl/member", self.psrl_member)
        return self.psrl_member

    def _store_transition(
        self,
        replay_buffer: ReplayBuffer,
        buffer_action: np.ndarray,
        new_obs: np.ndarray | dict[str, np.ndarray],
        reward: np.ndarray,
        dones: np.ndarray,
        infos: list[dict[str, Any]],
    ) -> None:
        super()._store_transition(replay_buffer, buffer_action, new_obs, reward, dones, infos)
        if self.exploration == "psrl" and dones[0]:
            self.psrl_member = None  # the next episode gets a member of its own

    def train(self, gradient_steps: int, batch_size: int = 256) -> None:
        """One DCPU iteration: model learning, then the two constrained policy procedures."""
        self.policy.set_training_mode(True)
        self._update_learning_rate(
            [opt for learner in (self.local_learner, self.conservative_learner) for opt in learner.optimizers]
        )
        due = self._last_model_fit_step is None or self.num_timesteps - self._last_model_fit_step >= self.model_train_freq
        if not bool(self.dynamics.fitted):
            self._fit_dynamics()  # nothing to roll out yet: the first fit is not deferred
        elif due:
            self._fit_dynamics(background=self._fits_in_background)
        policy = self.policy
        policy.actor_prev.load_state_dict(policy.actor.state_dict())  # pi_{t-1}, frozen
        omega = float("nan")  # the confidence-set width along the last procedure's rollouts (one always runs)
        if self.exploration == "dcpu":
            # Each critic learns from where the critic of the policy its actor starts from is:
            # a procedure's own critic lags its actor by the other procedure's updates.
            hand_on_critics = self.hand_on_critics and self.local_update and self.conservative_update
            # Locally greedy update: q starts from pi_{t-1}, under the mean model.
            policy.hand_on(policy.actor, policy.actor_q)
            if self.local_update:
                if hand_on_critics:
                    self.local_learner.continue_from(self.conservative_learner)
                omega = self._improve(self.local_learner, "mean", gradient_steps, batch_size)
            # Conservative exploration update: pi starts from q_t, under the ensemble.
            policy.hand_on(policy.actor_q, policy.actor)
            if hand_on_critics:
                self.conservative_learner.continue_from(self.local_learner)
            mode, member = "ensemble", None
        elif self.exploration == "greedy":
            mode, member = "mixture", None
        elif self.exploration == "psrl":
            mode, member = "member", self._psrl_draw()
        else:  # ofu: the actor's u picks the next state inside the confidence set
            mode, member = "optimistic", None
        if self._runs_conservative_update:
            omega = self._improve(self.conservative_learner, mode, gradient_steps, batch_size, member)
        self.rollout_disagreement = omega
        self.logger.record("model/omega", omega)

        self._n_updates += gradient_steps
        self.logger.record("train/n_updates", self._n_updates, exclude="tensorboard")
        if self.planner_steps:
            self.logger.record("mpc/planner_ms_per_step", 1e3 * self.timings["planner"] / self.planner_steps)
        for name, buffer in (("local", self.local_buffer), ("conservative", self.conservative_buffer)):
            if buffer is not None:
                self.logger.record(f"model/{name}_buffer_size", buffer.size)
