"""rl-zoo3 integration: train, enjoy and record_video through our entry points, and Optuna tuning
with two concurrent worker processes on one journal storage."""

import runpy
import shutil
import subprocess
import sys
import zipfile
from importlib import resources
from pathlib import Path

import numpy as np
import optuna
import pytest
import yaml

import sb3_dcpu.__main__ as main_job
from benchmarks import algos
from sb3_dcpu.zoo import default_config_path, register_with_zoo, run_zoo_script
from sb3_dcpu.zoo.registry import InferenceDCPU

ROOT = Path(__file__).resolve().parents[1]
HYPERPARAMETER_FILE = ROOT / "zoo_hyperparams" / "dcpu.yml"

# Small networks and short iterations keep each zoo run to a few seconds.
TINY = [
    "-params",
    "learning_starts:100",
    "train_freq:50",
    "gradient_steps:5",
    "model_kwargs:dict(hidden_sizes=(32,32),max_epochs=20)",
    "rollout_batch_size:32",
    "policy_kwargs:dict(net_arch=[32,32])",
]


def zoo(script: str, *args: str, cwd: Path) -> subprocess.CompletedProcess:
    result = subprocess.run(
        [sys.executable, "-m", f"sb3_dcpu.{script}", *args], cwd=cwd, capture_output=True, text=True, timeout=600
    )
    assert result.returncode == 0, result.stdout[-3000:] + result.stderr[-3000:]
    return result


@pytest.fixture(scope="module")
def trained(tmp_path_factory) -> Path:
    cwd = tmp_path_factory.mktemp("zoo")
    zoo(
        "train",
        *("--algo", "dcpu", "--env", "Pendulum-v1", "-n", "300", "--seed", "0", "-f", "logs"),
        *("--eval-freq", "150", "--eval-episodes", "1", "--save-freq", "150"),
        *TINY,
        cwd=cwd,
    )
    return cwd


def test_train_writes_the_zoo_outputs(trained):
    run = trained / "logs" / "dcpu" / "Pendulum-v1_1"
    for name in ["Pendulum-v1.zip", "best_model.zip", "rl_model_150_steps.zip", "evaluations.npz"]:
        assert (run / name).is_file(), name
    assert len(np.load(run / "evaluations.npz")["timesteps"]) == 2
    config = yaml.unsafe_load((run / "Pendulum-v1" / "config.yml").read_text())  # rl_zoo3 writes an OrderedDict
    saved = dict(config)
    # The defaults of zoo_hyperparams/dcpu.yml were read (no -conf given), -params on top.
    assert saved["eta1"] == 0.1 and saved["learning_starts"] == 100
    assert saved["model_kwargs"] == {"hidden_sizes": (32, 32), "max_epochs": 20}  # -params replaces the entry's dict


@pytest.mark.parametrize("which", [[], ["--load-best"], ["--load-checkpoint", "150"]])
def test_enjoy_loads_what_train_wrote(trained, which):
    result = zoo(
        "enjoy", "--algo", "dcpu", "--env", "Pendulum-v1", "-f", "logs", "-n", "20", "--no-render", *which, cwd=trained
    )
    expected = {(): "Pendulum-v1.zip", ("--load-best",): "best_model.zip"}.get(tuple(which), "rl_model_150_steps.zip")
    assert expected in result.stdout


def test_loading_for_enjoy_does_not_allocate_the_replay_buffer(trained):
    register_with_zoo(inference=True)
    model = InferenceDCPU.load(trained / "logs" / "dcpu" / "Pendulum-v1_1" / "Pendulum-v1.zip")
    assert model.replay_buffer.buffer_size == 1


def test_record_video(trained):
    zoo("record_video", "--algo", "dcpu", "--env", "Pendulum-v1", "-f", "logs", "-n", "20", "-o", "videos", cwd=trained)
    assert list((trained / "videos").glob("*.mp4"))


def test_sb3_algorithms_stay_available(tmp_path):
    zoo(
        "train",
        "--algo",
        "sac",
        "--env",
        "Pendulum-v1",
        "-n",
        "200",
        "-f",
        "logs",
        "-params",
        "learning_starts:100",
        cwd=tmp_path,
    )
    assert (tmp_path / "logs" / "sac" / "Pendulum-v1_1" / "Pendulum-v1.zip").is_file()


def test_two_workers_tune_one_study_on_a_journal_file(tmp_path):
    storage = str(tmp_path / "study.log")
    command = [
        sys.executable,
        "-m",
        "sb3_dcpu.train",
        *("--algo", "dcpu", "--env", "Pendulum-v1", "-n", "150", "-f", "logs", "-optimize"),
        *("--n-trials", "1", "--n-jobs", "1", "--sampler", "random", "--pruner", "none"),
        *("--n-evaluations", "1", "--eval-episodes", "1", "--storage", storage, "--study-name", "dcpu-test"),
        "--no-optim-plots",
        *TINY,
    ]
    # Two real worker processes at once, as on two machines sharing a disk.
    workers = [
        subprocess.Popen(command, cwd=tmp_path, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True) for _ in range(2)
    ]
    outputs = [worker.communicate(timeout=600)[0] for worker in workers]
    for worker, output in zip(workers, outputs, strict=True):
        assert worker.returncode == 0, output[-3000:]
    study = optuna.load_study(
        study_name="dcpu-test", storage=optuna.storages.JournalStorage(optuna.storages.journal.JournalFileBackend(storage))
    )
    complete = [t for t in study.trials if t.state == optuna.trial.TrialState.COMPLETE]
    assert len(complete) == 2
    assert {"rollout_length", "real_ratio", "eta1", "eta2", "ensemble_size"} <= set(complete[0].params)

    # --trial-id replays a stored trial (rl_zoo3 ignores id 0, so replay trial 1).
    zoo(
        "train",
        *("--algo", "dcpu", "--env", "Pendulum-v1", "-n", "100", "-f", "replay", "--storage", storage),
        *("--study-name", "dcpu-test", "--trial-id", "1"),
        *TINY,
        cwd=tmp_path,
    )
    config = dict(
        yaml.unsafe_load((tmp_path / "replay" / "dcpu" / "Pendulum-v1_1" / "Pendulum-v1" / "config.yml").read_text())
    )
    assert config["eta2"] == pytest.approx(study.trials[1].params["eta2"])


def test_the_packaged_hyperparameter_file_is_the_top_level_one():
    packaged = resources.files("sb3_dcpu.zoo") / "dcpu.yml"
    assert packaged.read_bytes() == HYPERPARAMETER_FILE.read_bytes()
    assert default_config_path() == packaged


def test_the_loaders_read_the_packaged_file(tmp_path, monkeypatch):
    (tmp_path / "dcpu.yml").write_text("Marker-v0:\n  policy: MlpPolicy\n  eta1: 0.25\n")
    package_files = resources.files
    monkeypatch.setattr(resources, "files", lambda package: tmp_path if package == "sb3_dcpu.zoo" else package_files(package))
    assert main_job.hyperparameters("Marker-v0") == ({"eta1": 0.25}, "its zoo entry")
    assert algos.dcpu_hyperparameters("Marker-v0")[0] == {"eta1": 0.25}
    zoo_argv: list[str] = []
    monkeypatch.setattr(runpy, "run_module", lambda *args, **kwargs: zoo_argv.extend(sys.argv))
    run_zoo_script("train", argv=["--algo", "dcpu", "--env", "Marker-v0"])
    assert zoo_argv[-2:] == ["--conf-file", str(tmp_path / "dcpu.yml")]


def test_the_main_job_makes_its_envs_with_the_entrys_env_kwargs(monkeypatch):
    horizons = []

    def evaluate(model, env, **kwargs):
        horizons.extend([model.get_env().envs[0].spec.max_episode_steps, env.envs[0].spec.max_episode_steps])
        return 0.0, 0.0

    monkeypatch.setattr(main_job, "evaluate_policy", evaluate)
    main_job.main(["--env", "Pusher-v5", "--timesteps", "1", "--eval-episodes", "1"])
    assert horizons == [150, 150]  # the entry's horizon, the paper's; gymnasium's is 100
    assert main_job.make_env("Pendulum-v1").spec.max_episode_steps == 200  # an entry without env_kwargs


def test_a_wheel_holds_the_hyperparameter_file(tmp_path):
    source = tmp_path / "source"
    source.mkdir()
    for name in ("pyproject.toml", "setup.cfg", "README.md"):
        shutil.copy(ROOT / name, source / name)
    for folder in ("sb3_dcpu", "zoo_hyperparams"):  # the link is copied as a link, as a checkout has it
        shutil.copytree(ROOT / folder, source / folder, symlinks=True, ignore=shutil.ignore_patterns("__pycache__"))
    assert (source / "sb3_dcpu" / "zoo" / "dcpu.yml").is_symlink()
    command = [sys.executable, "-m", "pip", "wheel", "--no-deps", "--no-build-isolation", "-w", str(tmp_path), str(source)]
    subprocess.run(command, check=True, capture_output=True, timeout=300)
    (wheel,) = tmp_path.glob("sb3_dcpu-*.whl")
    with zipfile.ZipFile(wheel) as archive:
        assert archive.read("sb3_dcpu/zoo/dcpu.yml") == HYPERPARAMETER_FILE.read_bytes()
