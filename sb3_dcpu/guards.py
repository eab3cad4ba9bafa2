"""What keeps an update recoverable: weight snapshots, networks frozen or evaluated for a block, finiteness checks."""

import copy
from collections.abc import Iterator
from contextlib import contextmanager
from typing import Any

import torch as th


class Snapshot:
    """
    The last good state of modules, optimizers and plain tensors, restored when an update diverges.

    :param objects: Modules and optimizers (``state_dict``/``load_state_dict``) or tensors.
    """

    def __init__(self, objects: list[Any]) -> None:
        self.objects = objects
        self.states = [
            obj.detach().clone() if isinstance(obj, th.Tensor) else copy.deepcopy(obj.state_dict()) for obj in objects
        ]

    def restore(self, into: list[Any] | None = None) -> None:
        """
        Load the saved states back, into the objects they came from or into ``into``: objects of
        the same kinds and shapes, one for each (a copy, so the two never share a tensor).
        """
        with th.no_grad():
            for obj, state in zip(self.objects if into is None else into, self.states, strict=True):
                if isinstance(obj, th.Tensor):
                    obj.copy_(state)
                else:
                    obj.load_state_dict(state)


@contextmanager
def frozen(module: th.nn.Module) -> Iterator[None]:
    """
    ``module``'s parameters get no gradients inside the block (it is a constant of the loss);
    their ``requires_grad`` flags come back on leaving it, even through an exception or a Ctrl-C.

    :param module: The network to freeze.
    """
    flags = [param.requires_grad for param in module.parameters()]
    module.requires_grad_(False)
    try:
        yield
    finally:
        for param, flag in zip(module.parameters(), flags, strict=True):
            param.requires_grad_(flag)


@contextmanager
def evaluating(*modules: th.nn.Module) -> Iterator[None]:
    """
    ``modules`` in evaluation mode inside the block (batch-norm statistics are used, not
    updated), back in their previous modes on leaving it, even through an exception.

    :param modules: The networks to evaluate.
    """
    modes = [module.training for module in modules]
    for module in modules:
        module.train(False)
    try:
        yield
    finally:
        for module, mode in zip(modules, modes, strict=True):
            module.train(mode)


def all_finite(*tensors: th.Tensor) -> bool:
    return all(bool(th.isfinite(t).all()) for t in tensors)
