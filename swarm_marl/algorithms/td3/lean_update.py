"""SB3's ``TD3.train`` (hence DDPG's) with the same arithmetic and less overhead per gradient step.

``tests/test_learners_common.py`` holds :class:`LeanTD3TrainMixin` to SB3's own ``train``, parameter
for parameter.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import torch as th
import torch.nn.functional as F
from stable_baselines3.common.utils import polyak_update

if TYPE_CHECKING:  # the mixin is only ever mixed into this class
    from stable_baselines3 import TD3 as _TD3Base
else:
    _TD3Base = object


class LeanTD3TrainMixin(_TD3Base):
    """``TD3.train`` (and so DDPG's) with the same updates and less overhead per gradient step.

    Differences from SB3 2.9's ``TD3.train``, none of which changes a parameter:

    * the actor loss is computed with the critic's parameters frozen (``requires_grad_(False)``),
      so the backward pass computes only dQ/da, not the critic-parameter gradients that SB3 computes
      and then discards at the critic's next ``zero_grad``; since the action joins the critic after
      its convolutions, this also skips the critic's conv backward;
    * the soft target update uses ``torch._foreach_mul_`` / ``_foreach_add_`` over all tensors at
      once, the same two operations SB3's ``polyak_update`` performs tensor by tensor;
    * the target-policy noise is drawn only when it can be non-zero (DDPG sets ``target_noise_clip``
      to 0, so SB3 draws it and clamps it to 0);
    * losses are logged as the mean of detached tensors, converted once per call.
    """

    def train(self, gradient_steps: int, batch_size: int = 100) -> None:
        self.policy.set_training_mode(True)
        self._update_learning_rate([self.actor.optimizer, self.critic.optimizer])
        assert self.replay_buffer is not None
        if not hasattr(self, "_lean_targets"):
            self._lean_targets: tuple[list[th.Tensor], ...] = (
                list(self.critic.parameters()),
                list(self.critic_target.parameters()),
                list(self.actor.parameters()),
                list(self.actor_target.parameters()),
            )
        critic_params, critic_target_params, actor_params, actor_target_params = self._lean_targets
        target_noise = self.target_policy_noise > 0 and self.target_noise_clip > 0
        actor_losses, critic_losses = [], []
        for _ in range(gradient_steps):
            self._n_updates += 1
            replay_data = self.replay_buffer.sample(batch_size, env=self._vec_normalize_env)
            discounts = replay_data.discounts if replay_data.discounts is not None else self.gamma

            with th.no_grad():
                next_actions = self.actor_target(replay_data.next_observations)
                if target_noise:
                    noise = replay_data.actions.clone().data.normal_(0, self.target_policy_noise)
                    noise = noise.clamp(-self.target_noise_clip, self.target_noise_clip)
                    next_actions = (next_actions + noise).clamp(-1, 1)
                next_q_values = th.cat(self.critic_target(replay_data.next_observations, next_actions), dim=1)
                next_q_values, _ = th.min(next_q_values, dim=1, keepdim=True)
                target_q_values = replay_data.rewards + (1 - replay_data.dones) * discounts * next_q_values

            current_q_values = self.critic(replay_data.observations, replay_data.actions)
            critic_loss = sum(F.mse_loss(current_q, target_q_values) for current_q in current_q_values)
            assert isinstance(critic_loss, th.Tensor)
            critic_losses.append(critic_loss.detach())
            self.critic.optimizer.zero_grad()
            critic_loss.backward()
            self.critic.optimizer.step()

            if self._n_updates % self.policy_delay == 0:
                for param in critic_params:
                    param.requires_grad_(False)
                try:
                    actor_loss = -self.critic.q1_forward(
                        replay_data.observations, self.actor(replay_data.observations)
                    ).mean()
                    actor_losses.append(actor_loss.detach())
                    self.actor.optimizer.zero_grad()
                    actor_loss.backward()
                finally:
                    for param in critic_params:
                        param.requires_grad_(True)
                self.actor.optimizer.step()

                with th.no_grad():
                    th._foreach_mul_(critic_target_params, 1 - self.tau)
                    th._foreach_add_(critic_target_params, critic_params, alpha=self.tau)
                    th._foreach_mul_(actor_target_params, 1 - self.tau)
                    th._foreach_add_(actor_target_params, actor_params, alpha=self.tau)
                if self.critic_batch_norm_stats:
                    polyak_update(self.critic_batch_norm_stats, self.critic_batch_norm_stats_target, 1.0)
                if self.actor_batch_norm_stats:
                    polyak_update(self.actor_batch_norm_stats, self.actor_batch_norm_stats_target, 1.0)

        self.logger.record("train/n_updates", self._n_updates, exclude="tensorboard")
        if actor_losses:
            self.logger.record("train/actor_loss", th.stack(actor_losses).mean().item())
        if critic_losses:
            self.logger.record("train/critic_loss", th.stack(critic_losses).mean().item())
