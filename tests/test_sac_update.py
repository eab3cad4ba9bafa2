"""The SAC back end's update: its squashed samples, its stacked batches, its reference and its target average."""

import pytest
import torch as th
from stable_baselines3.common.logger import Logger

from sb3_dcpu import DCPU
from sb3_dcpu.distributions import sample_squashed, squashed_log_prob
from sb3_dcpu.inner import sac


@pytest.mark.parametrize("dims", [None, 1])
def test_sample_squashed_has_the_log_prob_and_gradients_of_its_gaussian_action(dims) -> None:
    # The log-density takes the drawn noise for (gaussian - mean) / std: the same value and gradients.
    gen = th.Generator().manual_seed(0)
    mean, log_std = th.randn(64, 3, generator=gen).requires_grad_(), (0.5 * th.randn(64, 3, generator=gen)).requires_grad_()
    th.manual_seed(1)
    actions, log_prob = sample_squashed(mean, log_std, dims)
    th.manual_seed(1)
    gaussian = mean + log_std.exp() * th.randn_like(mean)
    expected = squashed_log_prob(mean, log_std, gaussian, dims)
    th.testing.assert_close(actions, th.tanh(gaussian))
    th.testing.assert_close(log_prob, expected)
    weights = th.randn(64, generator=gen)  # a loss using both outputs, as SAC's actor loss does
    grads = th.autograd.grad((weights * log_prob).sum() + actions.sum(), (mean, log_std))
    expected_grads = th.autograd.grad((weights * expected).sum() + th.tanh(gaussian).sum(), (mean, log_std))
    for grad, expected_grad in zip(grads, expected_grads, strict=True):
        th.testing.assert_close(grad, expected_grad)


@pytest.fixture
def trained(tiny_kwargs) -> DCPU:
    """DCPU after its first iterations: a fitted model and rollouts in its model buffers."""
    model = DCPU("MlpPolicy", "Pendulum-v1", seed=0, real_ratio=0.25, **tiny_kwargs)
    model.learn(100)
    return model


@pytest.mark.parametrize("stack_rows", [sac.STACK_ROWS, 96])
def test_the_batches_of_an_update_come_in_stacks_of_real_then_model_rows(trained, monkeypatch, stack_rows) -> None:
    monkeypatch.setattr(sac, "STACK_ROWS", stack_rows)
    learner, batch_size = trained.local_learner, trained.batch_size
    real_rows = []

    def sample_real(n):
        batch = trained._sample_real(n)
        real_rows.append(batch.observations)
        return batch

    stacks = list(learner.batch_sampler(sample_real, batch_size)(7))
    expected = [7] if stack_rows >= 7 * batch_size else [3, 3, 1]  # 96 rows: 3 batches of 32 a stack
    assert [len(stack.observations) for stack in stacks] == expected
    n_real = round(0.25 * batch_size)
    model_obs = learner.buffer.observations[: learner.buffer.size]
    for stack, real in zip(stacks, real_rows, strict=True):
        for field in stack[:5]:
            assert field.shape[:2] == (len(stack.observations), batch_size)
        # Each batch: its own real rows first, then rows of the model buffer.
        th.testing.assert_close(stack.observations[:, :n_real].flatten(0, 1), real)
        model_part = stack.observations[:, n_real:].flatten(0, 1)
        assert (model_part[:, None] == model_obs[None]).all(dim=-1).any(dim=1).all()


def test_an_update_moves_the_target_by_tau_and_leaves_the_reference_as_it_was(trained) -> None:
    learner = trained.local_learner
    before = [p.detach().clone() for p in learner.critic_target.parameters()]
    reference = [p.detach().clone() for p in learner.reference.parameters()]
    learner.reference.train(True)  # the update evaluates it in evaluation mode, and gives its mode back
    sample = learner.batch_sampler(trained._sample_real, trained.batch_size)
    assert not learner.update(sample, 1, Logger(None, []))
    for target, old, critic in zip(learner.critic_target.parameters(), before, learner.critic.parameters(), strict=True):
        th.testing.assert_close(target, (1 - learner.tau) * old + learner.tau * critic)
    for param, old in zip(learner.reference.parameters(), reference, strict=True):
        assert th.equal(param, old)
    assert learner.reference.training
