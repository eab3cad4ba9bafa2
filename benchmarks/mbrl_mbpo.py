"""mbrl-lib's MBPO, with mbrl-lib's own configs, on gymnasium's v5 tasks: a peer for the sample-efficiency tables.

Run it with the separate venv that ``benchmarks/mbrl_env.sh`` makes (mbrl-lib pins an old
Hydra and gymnasium that the project's venv cannot hold), from the repository root::

    bash benchmarks/mbrl_env.sh
    .venv-mbrl/bin/python -m benchmarks.mbrl_mbpo --env HalfCheetah-v5 --seeds 0 1 2 --steps 100000

It writes ``<out-dir>/<experiment>.json`` with the structure that
:mod:`benchmarks.sample_efficiency` writes (kind ``sample_efficiency``, one run per seed
labelled ``mbpo-mbrl-lib``), so that ``python -m benchmarks.report`` renders it beside DCPU
and SAC. It shares ``benchmarks.protocol`` (the evaluation) and ``benchmarks.common`` (what
a result records) with the other benchmarks, which need only torch, PyYAML, numpy and
gymnasium, and imports omegaconf/hydra and mbrl inside the functions that train: never
sb3_dcpu or stable_baselines3, which that venv does not have.

**The configuration** is mbrl-lib's own, read from the files the installed ``mbrl`` package
ships: ``mbrl/examples/conf/algorithm/mbpo.yaml``, ``dynamics_model/gaussian_mlp_ensemble.yaml``
and ``overrides/mbpo_{halfcheetah,hopper,walker}.yaml``, with the top-level keys of
``conf/main.yaml`` (``log_frequency_agent``, ``save_video``, ``debug_mode``) and
``device=cpu``. The termination functions are mbrl-lib's (``no_termination``, ``hopper``,
``walker2d``, named by the override file's ``term_fn``); the v5 tasks keep the v2/v4
observation layout and healthy ranges those functions assume. ``--override key=value``
(omegaconf dot-list, e.g. ``overrides.num_sac_updates_per_step=1``) changes a value, and
``--smoke`` applies :data:`SMOKE` (a tiny setting to check the plumbing, not a benchmark).
Two adaptations that do not change the algorithm: ``_recursive_: false`` on the agent and
model configs (mbrl-lib 0.2.0 was written for Hydra 1.0, which did not instantiate nested
``_target_`` nodes; the Hydra that installs on Python 3.11 does unless told not to), and the
replay buffer's capacity (``overrides.num_steps``) set to ``--steps``.

**The training loop** is a replica of ``mbrl.algorithms.mbpo.train`` (mbrl-lib 0.2.0) built
from the same public pieces (``create_one_dim_tr_model``, ``create_replay_buffer``,
``ModelEnv``, ``ModelTrainer``, ``train_model_and_save_model_and_data``,
``rollout_model_and_populate_sac_buffer``, ``maybe_replace_sac_buffer``, ``SACAgent``) in
the same order, because ``train`` has no hook to evaluate every N steps. It differs in what
does not touch learning: mbrl-lib's own end-of-epoch evaluation (one episode, saving the
best ``sac.pth``), its logger and the model/data saves are left out, and the steps are counted as
real env steps from the first one: mbrl-lib's ``num_steps`` does not count the
``initial_exploration_steps`` its agent takes before the loop, ``--steps`` here does (and
evaluations fall in that phase too), so that the budget means what it means for DCPU and SAC.
mbrl-lib's deterministic action still draws from torch's global generator
(``GaussianPolicy.sample``), so every evaluation runs on a forked generator: training draws
the same numbers whatever ``--eval-freq`` and ``--eval-episodes`` are, as without evaluations
(mbrl-lib's own end-of-epoch episode draws them from training's stream). Checked with
``--smoke`` on HalfCheetah-v5, seed 0: evaluations every 200 and every 300 steps give the same
return at step 600, to the last bit.

**The protocol** is :mod:`benchmarks.sample_efficiency`'s: deterministic actions (SAC's mean),
``--eval-episodes`` episodes on a separate eval env whose resets are seeded
:data:`EVAL_SEED` + i, every ``--eval-freq`` real steps and at step 0 and at the end;
training seconds exclude the evaluations. Seeding follows mbrl-lib's ``examples/main.py`` and
``EnvHandler.make_env``: ``np.random.seed``, ``torch.manual_seed``, the env reset with the seed
and its spaces seeded with seed + 1 and seed + 2.

**Checkpoints**, as in :mod:`benchmarks.sample_efficiency`: ``--checkpoint-dir DIR`` saves
each seed's run in ``DIR/<experiment>/mbpo-mbrl-lib_seed<seed>/`` where an MBPO epoch ends
(every ``overrides.epoch_length`` steps of the loop that follows the initial exploration; with
``--checkpoint-freq``, a multiple of it, every that many), and ``--resume`` continues each
seed from there: a run longer than a sitting is stopped (or killed) and continued later,
losing at most one checkpoint interval. Without ``--resume``, a seed whose folder holds a
saved run is refused, before any run.
``state.pt`` (one ``torch.save``, written atomically, then ``curve.json``, its steps and
curve, which names it for :mod:`benchmarks.carry`) holds everything the rest of the run
depends on: the SAC agent (actor, critics, target critics, alpha and their optimizers), the
dynamics model (its normalizer and elites) and its trainer's optimizer, the replay buffer,
the SAC buffer and the loop's numpy generator (pickled together, so that the replay buffer
still shares it), the model env's ``torch.Generator``, numpy's and torch's global generators,
the training env's and its spaces' generators, the loop's counters, and the evaluation curve
with its training seconds. The env's physics are not saved: the next epoch starts with a
reset. The model env is made anew around the loaded model. A seed that finishes leaves its
record in ``run.json`` beside it, so that a resumed invocation of several seeds trains only
the unfinished ones. Both files hold the run's settings (the resolved config and the
protocol), and a run is resumed only with the same. Measured with ``--smoke`` on
HalfCheetah-v5 (epochs of 100 steps after 100 of exploration), one torch thread (the default
``--threads 1``): 1000 steps, seeds 0 and 1, evaluations every 100 steps, a checkpoint every
epoch, the process killed (``kill -9``) after the checkpoints at 300 and 500 steps of seed 0
and at 200 steps of seed 1 and resumed three times; and 600 steps, seed 0, evaluations every
200 steps, ``--checkpoint-freq 200``, killed after the checkpoint at 300 steps. Every
evaluation return of the resumed runs equals the uninterrupted run's to the last bit.
Training seconds are the sittings' up to their last checkpoints: a sitting's steps after its
last checkpoint are lost, not counted.
"""

import argparse
import json
import sys
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np

from benchmarks.common import RESULTS, code_version, refuse_fresh_start, replace_atomically, run_info, write_json
from benchmarks.protocol import Curve, eval_protocol, random_return, run_record

LABEL = "mbpo-mbrl-lib"
ALGO = "MBPO (mbrl-lib)"
# The packages whose versions the result records (this venv's, not the project's).
PACKAGES = ("mbrl", "torch", "gymnasium", "mujoco", "numpy", "hydra-core", "omegaconf")
# Each task's mbrl-lib override file (mbrl/examples/conf/overrides/<name>.yaml).
OVERRIDES = {"HalfCheetah-v5": "mbpo_halfcheetah", "Hopper-v5": "mbpo_hopper", "Walker2d-v5": "mbpo_walker"}
# A tiny setting that runs every part of the loop within a few hundred steps: plumbing only.
SMOKE = [
    "algorithm.initial_exploration_steps=100",
    "overrides.epoch_length=100",
    "overrides.freq_train_model=50",
    "overrides.effective_model_rollouts_per_step=4",
    "overrides.num_sac_updates_per_step=1",
    "overrides.num_epochs_train_model=2",
    "overrides.sac_hidden_size=64",
    "dynamics_model.hid_size=32",
    "dynamics_model.ensemble_size=3",
    "overrides.num_elites=2",
    "overrides.sac_batch_size=32",
    "overrides.model_batch_size=32",
]
# The loop's counters that a checkpoint holds, in the order train_mbpo unpacks them.
COUNTERS = ("real_steps", "env_steps", "updates_made", "epoch")


# ---------------- The protocol: numpy and gymnasium only, as in sample_efficiency -------------


class Evaluator(Curve):
    """
    The :class:`~benchmarks.protocol.Curve` of one MBPO run, its agent's deterministic policy
    evaluated every ``freq`` real steps.

    :param policy: The deterministic policy, ``obs -> action``.
    :param env: The eval env, separate from the training env.
    :param freq: Real steps between evaluations.
    :param episodes: Episodes per evaluation.
    :param tag: What the printed points start with.
    """

    def __init__(
        self, policy: Callable[[np.ndarray], np.ndarray], env: gym.Env, freq: int, episodes: int, tag: str = ""
    ) -> None:
        super().__init__(env, episodes, tag)
        self.policy = policy
        self.freq = freq

    def start_clock(self) -> None:
        """Training starts now: the step-0 evaluation is taken (unless resumed), outside the clock."""
        super().start_clock()
        if not self.points:  # a resumed run has its evaluations up to its checkpoint already
            self.evaluate(self.policy, 0)

    def step(self, steps: int) -> None:
        """Called after each real step with the number of real steps taken so far."""
        if steps % self.freq == 0:
            self.evaluate(self.policy, steps)

    def evaluate(self, policy: Callable[[Any], Any], steps: int) -> None:
        """The protocol's evaluation, on a forked torch generator (see the module docstring)."""
        import torch

        with torch.random.fork_rng():
            super().evaluate(policy, steps)

    def finish(self, steps: int) -> None:
        """The last point at the end of the budget, unless the last evaluation was there."""
        if self.points[-1]["steps"] != steps:
            self.evaluate(self.policy, steps)


def result_file(
    experiment: str,
    env_id: str,
    protocol: dict[str, Any],
    random: float,
    invocation: dict[str, Any],
    runs: list[dict[str, Any]],
    threshold: float | None = None,
) -> dict[str, Any]:
    """The result in sample_efficiency's structure: one invocation, its runs pointing at it."""
    for run in runs:
        run["invocation"] = 0
    return {
        "kind": "sample_efficiency",
        "experiment": experiment,
        "env": env_id,
        "max_episode_steps": None,
        "threshold": threshold,
        "protocol": protocol,
        "random_return": random,
        "invocations": [invocation],
        "runs": runs,
    }


# ---------------- Checkpoints: numpy, gymnasium and torch, without mbrl ----------------


def checkpoint_epochs(freq: int | None, epoch_length: int) -> int:
    """
    MBPO epochs between two checkpoints for ``--checkpoint-freq`` (``None``: every epoch).

    :param freq: Real steps between checkpoints.
    :param epoch_length: Real steps per MBPO epoch (``overrides.epoch_length``).
    :raises ValueError: If ``freq`` is not a positive multiple of ``epoch_length``.
    """
    if freq is None:
        return 1
    if freq < 1 or freq % epoch_length:
        raise ValueError(
            f"--checkpoint-freq={freq} is not a positive multiple of the MBPO epoch length, {epoch_length} real steps "
            f"(overrides.epoch_length): a checkpoint can only be taken where an epoch ends. Give a multiple of "
            f"{epoch_length}, or leave --checkpoint-freq out to save after every epoch."
        )
    return freq // epoch_length


class Checkpoint:
    """
    Where one seed's run is saved, ``<checkpoint-dir>/<experiment>/<label>_seed<seed>/`` as in
    :mod:`benchmarks.sample_efficiency`: ``state.pt``, everything the rest of the run depends
    on (see :func:`train_mbpo`), rewritten at the end of every ``every``-th MBPO epoch, and
    ``run.json``, the run's record once it has finished. Both hold the run's ``settings``: a
    run is continued only with the settings it was started with.

    :param folder: The seed's own folder.
    :param every: MBPO epochs between saves.
    :param settings: What the run's result depends on besides the code, ``name: value`` (JSON-serializable).
    """

    def __init__(self, folder: Path, every: int, settings: dict[str, Any]) -> None:
        self.folder = folder
        self.every = every
        # As they read back from run.json (tuples become lists), so that the comparison is like for like.
        self.settings = json.loads(json.dumps(settings))

    @classmethod
    def for_seed(cls, checkpoint_dir: Path, experiment: str, seed: int, every: int, settings: dict[str, Any]) -> "Checkpoint":
        """The checkpoint of ``seed``'s run in ``experiment``, under ``checkpoint_dir``."""
        return cls(cls.folder_for(checkpoint_dir, experiment, seed), every, settings)

    @staticmethod
    def folder_for(checkpoint_dir: Path, experiment: str, seed: int) -> Path:
        """The folder of ``seed``'s run in ``experiment``, under ``checkpoint_dir``."""
        return checkpoint_dir / experiment / f"{LABEL}_seed{seed}"

    @staticmethod
    def refuse_to_overwrite(checkpoint_dir: Path, experiment: str, seeds: list[int]) -> None:
        """Refuse to start afresh where one of ``seeds`` has a saved run (:func:`benchmarks.common.refuse_fresh_start`)."""
        for seed in seeds:
            refuse_fresh_start(Checkpoint.folder_for(checkpoint_dir, experiment, seed), ("state.pt", "run.json"))

    def save(self, state: dict[str, Any]) -> None:
        """
        Write ``state`` in one pickle, so that the objects that share one (the replay buffer's
        rng) still do; then ``curve.json``, which names it for :mod:`benchmarks.carry` (whose
        venv cannot unpickle mbrl-lib's objects): its steps and its evaluation curve.

        :param state: Everything the rest of the run depends on, its curve under ``"curve"`` and
            its real env steps under ``"counters"``.
        """
        import torch

        replace_atomically(self.folder / "state.pt", lambda tmp: torch.save({"settings": self.settings, **state}, tmp))
        steps = state["counters"]["real_steps"]
        write_json(self.folder / "curve.json", {"layout": "state.pt", "steps": steps, **state["curve"]})

    def load(self) -> dict[str, Any] | None:
        """The state that :meth:`save` wrote last, ``None`` if there is none."""
        import torch

        path = self.folder / "state.pt"
        if not path.exists():
            return None
        # Pickled mbrl-lib objects, not only tensors; the file is one this command wrote.
        state = torch.load(path, weights_only=False)
        self._check(state.pop("settings"), path)
        return state

    def finish(self, record: dict[str, Any]) -> None:
        """Record the finished run: a resumed invocation returns it instead of training the seed again."""
        write_json(self.folder / "run.json", {"settings": self.settings, "record": record})

    def finished(self) -> dict[str, Any] | None:
        """The record that :meth:`finish` wrote, ``None`` if the run has not finished."""
        path = self.folder / "run.json"
        if not path.exists():
            return None
        saved = json.loads(path.read_text())
        self._check(saved["settings"], path)
        return saved["record"]

    def _check(self, saved: dict[str, Any], path: Path) -> None:
        """Refuse a file of ``path`` whose ``saved`` settings are not this run's."""
        if saved != self.settings:
            changed = sorted(key for key in saved.keys() | self.settings.keys() if saved.get(key) != self.settings.get(key))
            raise ValueError(
                f"{path} is a run with other settings ({', '.join(changed)} differ): resume it with the options it was "
                f"started with, or give another --checkpoint-dir or --experiment to start afresh."
            )


# ---------------- mbrl-lib: its config and its MBPO loop ----------------


def mbrl_config(env_id: str, seed: int, steps: int, overrides: list[str]) -> tuple[Any, str]:
    """
    mbrl-lib's MBPO configuration for ``env_id`` from the files the installed package ships,
    and a sentence naming them and every value set here.

    :param env_id: One of :data:`OVERRIDES`.
    :param seed: The run's seed (``cfg.seed``).
    :param steps: Real env steps: the replay buffer's capacity (``overrides.num_steps``).
    :param overrides: omegaconf dot-list entries applied last.
    """
    import mbrl
    import omegaconf

    conf = Path(mbrl.__file__).parent / "examples" / "conf"
    files = {
        "algorithm": conf / "algorithm" / "mbpo.yaml",
        "dynamics_model": conf / "dynamics_model" / "gaussian_mlp_ensemble.yaml",
        "overrides": conf / "overrides" / f"{OVERRIDES[env_id]}.yaml",
    }
    main = omegaconf.OmegaConf.load(conf / "main.yaml")
    cfg = omegaconf.OmegaConf.create(
        {
            **{group: omegaconf.OmegaConf.load(path) for group, path in files.items()},
            "seed": seed,
            "device": "cpu",
            **{key: main[key] for key in ("log_frequency_agent", "save_video", "debug_mode")},
        }
    )
    set_here = [f"seed={seed}", "device=cpu", f"overrides.num_steps={steps}", f"overrides.env={env_id}"]
    cfg.overrides.num_steps = steps
    cfg.overrides.env = env_id
    # Hydra 1.0 semantics for the nested _target_ nodes (see the module docstring).
    cfg.algorithm.agent._recursive_ = False
    cfg.dynamics_model._recursive_ = False
    cfg = omegaconf.OmegaConf.merge(cfg, omegaconf.OmegaConf.from_dotlist(overrides))
    where = f"mbrl {mbrl.__version__} (installed) " + ", ".join(
        f"mbrl/examples/conf/{path.relative_to(conf)}" for path in files.values()
    )
    return cfg, f"{where}; set here: {', '.join(set_here + list(overrides))}"


def flat_hyperparameters(cfg: Any) -> dict[str, Any]:
    """The resolved config as ``group.key: value`` (the agent's unfilled shapes left out)."""
    import omegaconf

    resolved = omegaconf.OmegaConf.to_container(cfg, resolve=True)
    flat: dict[str, Any] = {}

    def walk(prefix: str, node: Any) -> None:
        if isinstance(node, dict):
            for key, value in node.items():
                walk(f"{prefix}{key}.", value)
        else:
            flat[prefix[:-1]] = node

    walk("", resolved)
    return flat


def rng_states(env: gym.Env, torch_generator: Any) -> dict[str, Any]:
    """
    The states of the random generators that a checkpoint's pickled objects do not hold:
    numpy's and torch's global ones, the model env's ``torch.Generator``, and the training
    env's and its spaces' (restored in place by :func:`restore_rng_states`).

    :param env: The training env.
    :param torch_generator: The generator the model env samples with.
    """
    import torch

    return {
        "np.random": np.random.get_state(),
        "torch": torch.get_rng_state(),
        "torch_generator": torch_generator.get_state(),
        "env": env.np_random.bit_generator.state,
        "action_space": env.action_space.np_random.bit_generator.state,
        "observation_space": env.observation_space.np_random.bit_generator.state,
    }


def restore_rng_states(states: dict[str, Any], env: gym.Env, torch_generator: Any) -> None:
    """
    Put back what :func:`rng_states` returned.

    :param states: The saved states.
    :param env: The training env, made and seeded as at the run's start.
    :param torch_generator: The generator the model env samples with.
    """
    import torch

    np.random.set_state(states["np.random"])
    torch.set_rng_state(states["torch"])
    torch_generator.set_state(states["torch_generator"])
    # In place: the env and its spaces keep the generator objects they were seeded with.
    env.np_random.bit_generator.state = states["env"]
    env.action_space.np_random.bit_generator.state = states["action_space"]
    env.observation_space.np_random.bit_generator.state = states["observation_space"]


def train_mbpo(
    cfg: Any,
    env: gym.Env,
    termination_fn: Any,
    steps: int,
    evaluator_for: Callable[[Any], Evaluator],
    checkpoint: Checkpoint | None = None,
    resume: bool = False,
) -> Evaluator:
    """
    ``mbrl.algorithms.mbpo.train``'s loop (mbrl-lib 0.2.0) for ``steps`` real env steps,
    evaluating after every real step through the evaluator that ``evaluator_for(agent)`` makes.

    With ``checkpoint``, the run is saved where every ``checkpoint.every``-th MBPO epoch ends
    (not after the last): the SAC agent (its actor, critics, target critics, alpha and their
    optimizers), the dynamics model (its normalizer and elites), the model trainer (its
    optimizer), the replay buffer, the SAC buffer and the loop's numpy ``rng``, pickled
    together so that the replay buffer still shares that ``rng``; :func:`rng_states`; the
    counters; the evaluator's :meth:`~benchmarks.protocol.Curve.curve_state`; and ``cfg`` as
    the run filled it in. The env's physics are not saved: the next epoch starts with a reset.

    :param cfg: The configuration from :func:`mbrl_config`.
    :param env: The training env, seeded.
    :param termination_fn: mbrl-lib's termination function for the task.
    :param steps: Real env steps, the initial exploration's included.
    :param evaluator_for: Makes the evaluator of the SAC agent it is given.
    :param checkpoint: Where the run is saved, if it is.
    :param resume: Continue from ``checkpoint``'s state where there is one (else start afresh).
    """
    import hydra.utils
    import mbrl.models
    import mbrl.planning
    import mbrl.util
    import mbrl.util.common
    import mbrl.util.math
    import torch
    from mbrl.algorithms.mbpo import maybe_replace_sac_buffer, rollout_model_and_populate_sac_buffer
    from mbrl.planning.sac_wrapper import SACAgent

    obs_shape = env.observation_space.shape
    act_shape = env.action_space.shape
    mbrl.planning.complete_agent_cfg(env, cfg.algorithm.agent)
    torch_generator = torch.Generator(device=cfg.device)
    saved = checkpoint.load() if checkpoint is not None and resume else None
    if saved is None:
        agent = SACAgent(hydra.utils.instantiate(cfg.algorithm.agent))
        evaluator = evaluator_for(agent)
        rng = np.random.default_rng(seed=cfg.seed)
        if cfg.seed is not None:
            torch_generator.manual_seed(cfg.seed)
        dynamics_model = mbrl.util.common.create_one_dim_tr_model(cfg, obs_shape, act_shape)
        dtype = np.double if cfg.algorithm.get("normalize_double_precision", False) else np.float32
        replay_buffer = mbrl.util.common.create_replay_buffer(
            cfg, obs_shape, act_shape, rng=rng, obs_type=dtype, action_type=dtype, reward_type=dtype
        )
        evaluator.start_clock()
        real_steps = 0

        # mbrl-lib's rollout_agent_trajectories for the initial exploration, step by step so that
        # the evaluations fall where they are due (it resets with seed=None, as here).
        explore_agent = mbrl.planning.RandomAgent(env) if cfg.algorithm.random_initial_explore else agent
        explore_kwargs = {} if cfg.algorithm.random_initial_explore else {"sample": True, "batched": False}
        initial = min(cfg.algorithm.initial_exploration_steps, steps)
        terminated = truncated = True
        while real_steps < initial:
            if terminated or truncated:
                obs, _ = env.reset()
                explore_agent.reset()
            obs, _, terminated, truncated, _ = mbrl.util.common.step_env_and_add_to_buffer(
                env, obs, explore_agent, explore_kwargs, replay_buffer
            )
            real_steps += 1
            evaluator.step(real_steps)
        model_trainer = mbrl.models.ModelTrainer(
            dynamics_model, optim_lr=cfg.overrides.model_lr, weight_decay=cfg.overrides.model_wd, logger=None
        )
        sac_buffer = None
        # env_steps is mbrl.algorithms.mbpo.train's counter of its loop's steps.
        updates_made = env_steps = epoch = 0
    else:
        agent, dynamics_model, model_trainer = saved["agent"], saved["dynamics_model"], saved["model_trainer"]
        replay_buffer, sac_buffer, rng = saved["replay_buffer"], saved["sac_buffer"], saved["rng"]
        restore_rng_states(saved["rng_states"], env, torch_generator)
        cfg.merge_with(saved["cfg"])  # the model's sizes that creating it filled in, which the record holds
        # Creating an optimizer imports torch._dynamo (seconds): a fresh run does it before its clock
        # starts, an unpickled optimizer at its first step, inside the clock. Imported here instead.
        import torch._dynamo  # noqa: F401

        real_steps, env_steps, updates_made, epoch = (saved["counters"][key] for key in COUNTERS)
        evaluator = evaluator_for(agent)
        evaluator.restore_curve(saved["curve"])
        evaluator.start_clock()
        print(f"{evaluator.tag}: resumed at {real_steps} steps (epoch {epoch})", flush=True)

    # From here on, mbrl.algorithms.mbpo.train's loop.
    rollout_batch_size = cfg.overrides.effective_model_rollouts_per_step * cfg.algorithm.freq_train_model
    trains_per_epoch = int(np.ceil(cfg.overrides.epoch_length / cfg.overrides.freq_train_model))
    # Made anew on resuming: it holds the env, and its other state is set by each rollout's reset.
    model_env = mbrl.models.ModelEnv(env, dynamics_model, termination_fn, None, generator=torch_generator)
    logger = None  # mbrl-lib's SAC update only logs when given a logger
    while real_steps < steps:
        rollout_length = int(mbrl.util.math.truncated_linear(*(list(cfg.overrides.rollout_schedule) + [epoch + 1])))
        sac_buffer_capacity = rollout_length * rollout_batch_size * trains_per_epoch
        sac_buffer_capacity *= cfg.overrides.num_epochs_to_retain_sac_buffer
        sac_buffer = maybe_replace_sac_buffer(sac_buffer, obs_shape, act_shape, sac_buffer_capacity, cfg.seed)
        obs = None
        terminated = truncated = False
        for steps_epoch in range(cfg.overrides.epoch_length):
            if real_steps >= steps:
                break
            if steps_epoch == 0 or terminated or truncated:
                obs, _ = env.reset()
                terminated = truncated = False
            next_obs, _, terminated, truncated, _ = mbrl.util.common.step_env_and_add_to_buffer(
                env, obs, agent, {}, replay_buffer
            )
            if (env_steps + 1) % cfg.overrides.freq_train_model == 0:
                mbrl.util.common.train_model_and_save_model_and_data(
                    dynamics_model, model_trainer, cfg.overrides, replay_buffer, work_dir=None
                )
                rollout_model_and_populate_sac_buffer(
                    model_env,
                    replay_buffer,
                    agent,
                    sac_buffer,
                    cfg.algorithm.sac_samples_action,
                    rollout_length,
                    rollout_batch_size,
                )
            for _ in range(cfg.overrides.num_sac_updates_per_step):
                use_real_data = rng.random() < cfg.algorithm.real_data_ratio
                which_buffer = replay_buffer if use_real_data else sac_buffer
                if (env_steps + 1) % cfg.overrides.sac_updates_every_steps != 0 or len(
                    which_buffer
                ) < cfg.overrides.sac_batch_size:
                    break
                agent.sac_agent.update_parameters(
                    which_buffer, cfg.overrides.sac_batch_size, updates_made, logger, reverse_mask=True
                )
                updates_made += 1
            if (env_steps + 1) % cfg.overrides.epoch_length == 0:
                epoch += 1  # mbrl-lib evaluates one episode here, which changes no update
            env_steps += 1
            real_steps += 1
            obs = next_obs
            evaluator.step(real_steps)
        # An epoch has just ended (the loop breaks early only at the end of the budget): the next
        # one starts with a reset, so the env's physics need not be saved, only its generators.
        if checkpoint is not None and real_steps < steps and epoch % checkpoint.every == 0:
            saving = time.perf_counter()
            checkpoint.save(
                {
                    "agent": agent,
                    "dynamics_model": dynamics_model,
                    "model_trainer": model_trainer,
                    "replay_buffer": replay_buffer,
                    "sac_buffer": sac_buffer,
                    "rng": rng,
                    "rng_states": rng_states(env, torch_generator),
                    "counters": dict(zip(COUNTERS, (real_steps, env_steps, updates_made, epoch), strict=True)),
                    "curve": evaluator.curve_state(),
                    "cfg": cfg,
                }
            )
            evaluator.exclude(time.perf_counter() - saving)  # saving is not training
    evaluator.finish(real_steps)
    return evaluator


def run_one(args: argparse.Namespace, seed: int, experiment: str) -> dict[str, Any]:
    """
    Train one seed with mbrl-lib's MBPO and periodic evaluations; return its record. With
    ``--checkpoint-dir`` the run is saved, its record too once it has finished; with
    ``--resume`` a finished run's record is returned without training and an unfinished one
    continues from its checkpoint.
    """
    import mbrl.env.termination_fns
    import torch

    overrides = (SMOKE if args.smoke else []) + list(args.override)
    cfg, source = mbrl_config(args.env, seed, args.steps, overrides)
    checkpoint = None
    if args.checkpoint_dir is not None:
        every = checkpoint_epochs(args.checkpoint_freq, cfg.overrides.epoch_length)
        settings = {
            **flat_hyperparameters(cfg),
            "eval_freq": args.eval_freq,
            "eval_episodes": args.eval_episodes,
            "code_version": code_version(),  # a finished run's record is of the code that made it
        }
        checkpoint = Checkpoint.for_seed(args.checkpoint_dir, experiment, seed, every, settings)
        record = checkpoint.finished() if args.resume else None
        if record is not None:
            print(f"{LABEL} seed {seed}: finished in an earlier sitting ({checkpoint.folder / 'run.json'})", flush=True)
            return record
    # As mbrl-lib's examples/main.py and EnvHandler.make_env seed a run.
    np.random.seed(seed)
    torch.manual_seed(seed)
    env = gym.make(args.env)
    env.reset(seed=seed)
    env.observation_space.seed(seed + 1)
    env.action_space.seed(seed + 2)
    termination_fn = getattr(mbrl.env.termination_fns, cfg.overrides.term_fn)

    def evaluator_for(agent: Any) -> Evaluator:
        return Evaluator(agent.act, gym.make(args.env), args.eval_freq, args.eval_episodes, tag=f"{LABEL} seed {seed}")

    started = time.perf_counter()
    evaluator = train_mbpo(cfg, env, termination_fn, args.steps, evaluator_for, checkpoint, args.resume)
    last = evaluator.points[-1]
    print(
        f"{LABEL} seed {seed}: return {last['return']:.1f} after {last['steps']} steps, {last['train_seconds']:.0f} s "
        f"training ({last['steps'] / max(last['train_seconds'], 1e-9):.1f} steps/s; "
        f"{time.perf_counter() - started:.0f} s with evaluations)",
        flush=True,
    )
    record = run_record(LABEL, ALGO, seed, evaluator.points, flat_hyperparameters(cfg), source, torch.get_num_threads())
    if checkpoint is not None:
        checkpoint.finish(record)
    return record


def parse_args(argv: list[str] | None = None) -> argparse.Namespace:
    """
    The command's options.

    :param argv: The command line (default: this process's arguments).
    """
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--env", default="HalfCheetah-v5", choices=sorted(OVERRIDES))
    parser.add_argument("--seeds", nargs="+", type=int, default=[0, 1, 2])
    parser.add_argument("--steps", type=int, default=100_000, help="real env steps per run, initial exploration included")
    parser.add_argument("--eval-freq", type=int, default=1000)
    parser.add_argument("--eval-episodes", type=int, default=5)
    parser.add_argument("--threshold", type=float, default=None, help="return the report counts steps and seconds to")
    parser.add_argument("--threads", type=int, default=1, help="torch threads (0: torch's default)")
    parser.add_argument("--experiment", default=None, help="result file name (default: <env>-mbpo-mbrl-lib)")
    parser.add_argument("--out-dir", type=Path, default=RESULTS)
    parser.add_argument("--override", nargs="*", default=[], help="omegaconf dot-list entries, e.g. overrides.num_elites=5")
    parser.add_argument("--smoke", action="store_true", help="a tiny model and rollout setting: plumbing only")
    parser.add_argument("--checkpoint-dir", type=Path, default=None, help="save every run here, for --resume")
    parser.add_argument(
        "--checkpoint-freq",
        type=int,
        default=None,
        help="real steps between saves, a multiple of overrides.epoch_length (default: every MBPO epoch)",
    )
    parser.add_argument("--resume", action="store_true", help="continue each run from its checkpoint")
    args = parser.parse_args(argv)
    if args.resume and args.checkpoint_dir is None:
        parser.error("--resume needs --checkpoint-dir, the folder the runs were saved in")
    return args


def main(argv: list[str] | None = None) -> dict[str, Any]:
    import torch

    arguments = sys.argv[1:] if argv is None else list(argv)
    args = parse_args(arguments)
    if args.threads:
        torch.set_num_threads(args.threads)
    invocation = {**run_info("benchmarks.mbrl_mbpo", arguments, PACKAGES), "threads": args.threads}
    experiment = args.experiment or f"{args.env}-{LABEL}"
    if args.checkpoint_dir is not None and not args.resume:
        Checkpoint.refuse_to_overwrite(args.checkpoint_dir, experiment, args.seeds)
    runs = [run_one(args, seed, experiment) for seed in args.seeds]
    protocol = eval_protocol(args.eval_freq, args.eval_episodes)
    result = result_file(
        experiment, args.env, protocol, random_return(args.env, None, args.eval_episodes), invocation, runs, args.threshold
    )
    path = write_json(args.out_dir / f"{experiment}.json", result)
    print(f"wrote {path}")
    return result


if __name__ == "__main__":
    main()
