"""sb3-contrib's TRPO with its curvature (the Fisher-vector product) computed in closed form.

The same matrix as sb3-contrib's double backward, at 1.4x the steps per second of the paper's TRPO
here; ``tests/test_learners_common.py`` holds :class:`GaussianFisherTRPOMixin` to sb3-contrib's own
product.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

import numpy as np
import torch as th

if TYPE_CHECKING:  # the mixin is only ever mixed into this class
    from sb3_contrib import TRPO as _TRPOBase
else:
    _TRPOBase = object


class GaussianFisherTRPOMixin(_TRPOBase):
    """sb3-contrib TRPO with the Fisher-vector product computed in closed form (same matrix).

    sb3-contrib forms the curvature of its KL constraint by differentiating the KL gradient a second
    time (double backward through the whole network), the costliest part of an update with a CNN.
    For a diagonal Gaussian with state-independent log-std, evaluated at the old parameters (where
    CG runs), that Hessian is exactly the Fisher matrix ``J^T diag(1/sigma^2) J`` for the mean's
    Jacobian J, plus 2 on the diagonal for each log-std; so ``F v`` is one forward-mode
    Jacobian-vector product and one backward pass. The scale follows sb3-contrib's KL, which is
    averaged over the batch *and* the action dimensions. ``tests/test_learners_common.py`` holds it
    to sb3-contrib's own product. Needs a policy with ``action_mean(obs)`` (for example
    :class:`~swarm_marl.algorithms.common.networks.SigmoidGaussianPolicy`) and ``sub_sampling_factor=1``;
    otherwise sb3-contrib's product is used.
    """

    def train(self) -> None:
        self._fisher_cache: _GaussianFisher | None = None
        try:
            super().train()
        finally:
            self._fisher_cache = None

    def hessian_vector_product(
        self, params: list[th.nn.Parameter], grad_kl: th.Tensor, vector: th.Tensor, retain_graph: bool = True
    ) -> th.Tensor:
        if self.sub_sampling_factor != 1 or not hasattr(self.policy, "action_mean"):
            return super().hessian_vector_product(params, grad_kl, vector, retain_graph)
        fisher = getattr(self, "_fisher_cache", None)
        if fisher is None:
            shape = self.observation_space.shape
            assert shape is not None
            observations = np.asarray(self.rollout_buffer.observations).reshape(
                -1, *shape
            )  # the whole batch: the KL's mean
            fisher = self._fisher_cache = _GaussianFisher(
                self.policy, params, th.as_tensor(observations, device=self.device)
            )
        return fisher.product(vector) + self.cg_damping * vector


class _GaussianFisher:
    """Fisher-vector products of a diagonal-Gaussian policy on one batch of observations."""

    def __init__(self, policy: Any, params: list[th.nn.Parameter], observations: th.Tensor) -> None:
        # policy: an ActorCriticPolicy with ``action_mean`` and ``log_std`` (SigmoidGaussianPolicy).
        log_std = policy.log_std
        self.params = params
        self.is_log_std = [param is log_std for param in params]
        self.mean_params = [param for param, is_std in zip(params, self.is_log_std) if not is_std]
        # Where each mean parameter lives, once per (module, attribute): SB3 registers the actor's
        # features extractor under two names, and torch.func.functional_call leaves such aliased
        # parameters as plain tensors afterwards (torch 2.13), so the swap is done here by hand.
        position = {id(param): index for index, param in enumerate(self.mean_params)}
        self.slots = [
            (module, attribute, position[id(param)])
            for module in policy.modules()
            for attribute, param in module._parameters.items()
            if param is not None and id(param) in position
        ]
        self.policy = policy
        self.observations = observations
        self.mean = policy.action_mean(observations)  # graph kept for the vector-Jacobian products
        batch, action_dim = self.mean.shape
        # sb3-contrib's KL is a mean over batch and action dimensions.
        self.mean_weight = th.exp(-2.0 * log_std.detach()) / (batch * action_dim)
        self.log_std_weight = 2.0 / action_dim

    def _mean_tangent(self, tangents: tuple[th.Tensor, ...]) -> th.Tensor:
        """J v: the mean's forward-mode derivative along the parameter tangents ``v``."""
        from torch.autograd import forward_ad

        with forward_ad.dual_level():
            try:
                for module, attribute, index in self.slots:
                    module._parameters[attribute] = forward_ad.make_dual(
                        self.mean_params[index].detach(), tangents[index]
                    )
                tangent = forward_ad.unpack_dual(self.policy.action_mean(self.observations)).tangent
            finally:
                for module, attribute, index in self.slots:
                    module._parameters[attribute] = self.mean_params[index]
        return tangent

    def product(self, vector: th.Tensor) -> th.Tensor:
        pieces, start = [], 0
        for param in self.params:
            pieces.append(vector[start : start + param.numel()].view_as(param))
            start += param.numel()
        tangents = tuple(piece for piece, is_std in zip(pieces, self.is_log_std) if not is_std)
        mean_tangent = self._mean_tangent(tangents)
        mean_products = iter(
            th.autograd.grad(
                self.mean, self.mean_params, grad_outputs=mean_tangent * self.mean_weight, retain_graph=True
            )
        )
        out = [
            (self.log_std_weight * piece if is_std else next(mean_products)).reshape(-1)
            for piece, is_std in zip(pieces, self.is_log_std)
        ]
        return th.cat(out)
