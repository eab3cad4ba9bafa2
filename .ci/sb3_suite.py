"""
Run Stable-Baselines3's own tests on DCPU, as SB3 runs them on SAC.

The script downloads the source distribution of the *installed* stable-baselines3 version
(``pip download --no-deps --no-binary :all: stable-baselines3==<version>``), extracts its
``tests/``, adds DCPU wherever SAC appears in a list, set or dict of algorithms of the test
modules below (``[A2C, SAC, TD3]`` gets ``DCPU`` after ``SAC``; a row ``(SAC, kwargs)`` of a
parametrize list gets a twin ``(DCPU, kwargs)``; ``{SAC: x}`` gets ``DCPU: x``), and runs the
DCPU cases only (``-k DCPU``). No assertion is changed. Cases of spaces DCPU does not support
(discrete actions, images) and of SAC features it lacks (gSDE, n-step returns, the
memory-efficient buffer) are skipped, with the reason. As SB3 moves, the contract stays checked.

Usage: ``python .ci/sb3_suite.py [pytest arguments]``; exit status that of pytest.
``tests/test_sb3_suite.py`` (marked slow) runs it as part of the test suite.
"""

import ast
import importlib.metadata
import os
import subprocess
import sys
import tarfile
import tempfile
from pathlib import Path
from typing import Any

import pytest

import sb3_dcpu
from sb3_dcpu.config import Unsupported

# SB3's test modules that run SAC with other algorithms (images and Dict observations left out: DCPU has neither).
TEST_MODULES = (
    "test_callbacks.py",
    "test_custom_policy.py",
    "test_deterministic.py",
    "test_predict.py",
    "test_run.py",
    "test_save_load.py",
    "test_spaces.py",
    "test_train_eval_mode.py",
)
# Small models: SB3's tests give step budgets sized for SAC, not for DCPU's default 5x200 ensemble.
SMALL = dict(
    model_kwargs=dict(ensemble_size=3, hidden_sizes=(32, 32), batch_size=32, max_epochs=3),
    rollout_batch_size=32,
    gradient_steps=5,
)


class DCPU(sb3_dcpu.DCPU):
    """DCPU with :data:`SMALL` defaults; a case of a space, policy or SAC feature DCPU does not support is skipped."""

    def __init__(self, policy: Any, env: Any, **kwargs: Any) -> None:
        try:
            super().__init__(policy, env, **{**SMALL, **kwargs})
        except Unsupported as error:
            pytest.skip(f"DCPU does not support it: {error}")


class _AddDCPU(ast.NodeTransformer):
    """Add DCPU next to SAC in the literal lists, sets and dicts of algorithms."""

    @staticmethod
    def _is_sac(node: ast.AST) -> bool:
        return isinstance(node, ast.Name) and node.id == "SAC"

    def _with_dcpu(self, elements: list[ast.expr]) -> list[ast.expr]:
        out: list[ast.expr] = []
        for element in elements:
            out.append(element)
            if self._is_sac(element):
                out.append(ast.Name("DCPU", ast.Load()))
            elif isinstance(element, ast.Tuple) and element.elts and self._is_sac(element.elts[0]):
                out.append(ast.Tuple([ast.Name("DCPU", ast.Load()), *element.elts[1:]], ast.Load()))
        return out

    def visit_List(self, node: ast.List) -> ast.List:
        self.generic_visit(node)
        node.elts = self._with_dcpu(node.elts)
        return node

    def visit_Set(self, node: ast.Set) -> ast.Set:
        self.generic_visit(node)
        node.elts = self._with_dcpu(node.elts)
        return node

    def visit_Dict(self, node: ast.Dict) -> ast.Dict:
        self.generic_visit(node)
        for key, value in list(zip(node.keys, node.values, strict=True)):
            if key is not None and self._is_sac(key):
                node.keys.append(ast.Name("DCPU", ast.Load()))
                node.values.append(value)
        return node


def add_dcpu(source: str) -> str:
    """The test module ``source`` with DCPU added to its algorithms and imported from this script."""
    tree = _AddDCPU().visit(ast.parse(source))
    tree.body.insert(0, ast.ImportFrom("sb3_suite", [ast.alias("DCPU")], 0))
    return ast.unparse(ast.fix_missing_locations(tree))


def fetch_tests(workdir: Path) -> Path:
    """Download the installed SB3's source distribution; extract its tests and pytest configuration into ``workdir``."""
    version = importlib.metadata.version("stable-baselines3")
    subprocess.run(
        [sys.executable, "-m", "pip", "download", "--quiet", "--no-deps", "--no-binary", ":all:"]
        + [f"stable-baselines3=={version}", "--dest", str(workdir)],
        check=True,
    )
    (archive,) = workdir.glob("stable_baselines3-*.tar.gz")
    root = f"stable_baselines3-{version}/"
    with tarfile.open(archive) as tar:
        members = [m for m in tar.getmembers() if m.name.startswith(f"{root}tests/") or m.name == f"{root}pyproject.toml"]
        for member in members:
            member.name = member.name[len(root) :]
        tar.extractall(workdir, members, filter="data")
    for name in TEST_MODULES:
        path = workdir / "tests" / name
        path.write_text(add_dcpu(path.read_text()))
    return workdir / "tests"


def main(pytest_args: list[str]) -> int:
    with tempfile.TemporaryDirectory(prefix="sb3-suite-") as tmp:
        workdir = Path(tmp)
        tests = fetch_tests(workdir)
        env = {**os.environ, "PYTHONPATH": os.pathsep.join([str(Path(__file__).parent), os.environ.get("PYTHONPATH", "")])}
        command = [sys.executable, "-m", "pytest", *(str(tests / name) for name in TEST_MODULES), "-k", "DCPU", "-rs"]
        # The rest of the extracted tests/ (its helpers) is importable, SB3's pytest configuration applies.
        return subprocess.run([*command, "-p", "no:cacheprovider", *pytest_args], cwd=workdir, env=env).returncode


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
