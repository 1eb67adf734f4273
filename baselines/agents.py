"""The guided agents of the paper, each a few hooks on :class:`~rllg_envs.baselines.sac.SAC`.

============  ======================  =============================  =====================
agent         acts with               critic target at s'            extra
============  ======================  =============================  =====================
sac           π_θ                     π_θ (+ entropy)                —
sag           a_g where λ ≥ λ⁻        a_g where λ(s') ≥ λ⁻, else π_θ —
naive-sag     a_g where λ ≥ λ⁻        π_θ                            —
pig           π_θ                     π_θ                            −β·λ·log π_θ(a_g|s) in the actor loss
rg            π_θ                     π_θ                            r + β·λ·log π_θ(a_g|s)
pag           a_g + β·ξ where λ ≥ λ⁻  the PAG policy (current ξ)     ξ network, own temperature
============  ======================  =============================  =====================

λ and a_g come only from the public guide interface, evaluated on observations and
stored in the replay buffer (see ``replay.py``).  β follows the paper's schedules
(``schedules.py``).
"""

from __future__ import annotations

import math

import numpy as np
import torch

from rllg_envs.baselines import networks as nets
from rllg_envs.baselines.sac import SAC, SACConfig, adam_step
from rllg_envs.baselines.schedules import Schedule


class _Scheduled:
    """Mixin: a β coefficient that follows a schedule of the epoch."""

    def __init__(self, config: SACConfig, schedule: Schedule, seed: int = 0, compile: bool = True, fuse: int | None = None):
        self.schedule = schedule
        self.set_epoch(0)
        super().__init__(config, seed, compile, fuse)

    def set_epoch(self, epoch: int) -> None:
        self.beta = float(self.schedule(epoch))
        self._hyper = {"beta": torch.tensor(self.beta)}

    def hyper(self):
        return self._hyper


class _Switching:
    """Mixin: act with the guide where λ(s) >= λ⁻, with π_θ elsewhere."""

    def guide_actions(self, obs, guide_action, deterministic):
        return guide_action

    def act_batch(self, obs, guide_action, lam, deterministic):
        guided = lam >= self.config.lambda_threshold
        if guided.all():
            return self.guide_actions(obs, guide_action, deterministic), guided
        actions = self._policy_actions(obs, deterministic)
        if guided.any():
            actions[guided] = self.guide_actions(obs[guided], guide_action[guided], deterministic)
        return actions, guided


class SAG(_Switching, SAC):
    """Strict Action Guided: the switched policy, also in the critic target."""

    name = "sag"
    uses_guide = True

    def next_action(self, params, batch, noise, hyper):
        action, entropy = super().next_action(params, batch, noise, hyper)
        guided = batch["next_lam"] >= self.config.lambda_threshold
        # The guide is deterministic: no entropy term where it acts.
        return torch.where(guided[:, None], batch["next_ga"], action), torch.where(guided, 0.0, entropy)


class NaiveSAG(_Switching, SAC):
    """SAG's behaviour, but the critic target ignores the switch (Appendix C ablation)."""

    name = "naive-sag"
    uses_guide = True


class PIG(_Scheduled, SAC):
    """Policy-Improvement Guided: a λ-weighted log-likelihood of the guide action in the
    actor loss, with coefficient β_PIG."""

    name = "pig"
    uses_guide = True

    def actor_extra_loss(self, mean, log_std, batch, hyper):
        log_likelihood = nets.log_prob_of_action(mean, log_std, batch["ga"])
        return -hyper["beta"] * (batch["lam"] * log_likelihood).mean()


class RG(_Scheduled, SAC):
    """Reward Guided (Appendix D): r + β_RG·λ(s)·log π_θ(a_g(s)|s), with the current π_θ."""

    name = "rg"
    uses_guide = True

    def shaped_reward(self, params, batch, hyper):
        mean, log_std = self.policy(params, batch["obs"])
        metric = nets.log_prob_of_action(mean, log_std, batch["ga"])
        return batch["rew"] + hyper["beta"] * batch["lam"] * metric


class PAG(_Switching, _Scheduled, SAC):
    """Perturbed Action Guided (the paper's method).

    Acts ``clip(a_g + β·ξ, −1, 1)`` where λ(s) >= λ⁻, π_θ elsewhere.  ξ_φ(s, a_g) is a
    tanh-Gaussian network scaled to [−Φ, Φ], trained to maximise the λ-weighted
    ``min Q(s, clip(a_g + ξ))`` plus its own entropy bonus with its own automatically
    tuned temperature.  The perturbation is applied once (the authors' code perturbed an
    already perturbed action inside the ξ loss).
    """

    name = "pag"
    uses_guide = True
    noise_keys = ("pi", "pi_next", "xi", "xi_next")
    metric_names = SAC.metric_names + ("loss_xi", "logp_xi", "alpha_xi")

    def __init__(self, config: SACConfig, schedule: Schedule, seed: int = 0, compile: bool = True, fuse: int | None = None):
        self.phi = float(config.extra["phi"])
        if not self.phi > 0:
            raise ValueError(f"PAG: phi must be positive, got {self.phi}")
        super().__init__(config, schedule, seed, compile, fuse)

    def init_extra_params(self):
        o, a, h = self.config.obs_dim, self.config.act_dim, list(self.config.hidden)
        params = nets.init_mlp("xi", [o + a, *h, 2 * a], self.generator)
        params["xlog_alpha"] = torch.tensor(float(self.config.init_log_alpha))
        return params

    def perturbation(self, params, obs, guide_action, noise):
        """ξ ∈ [−Φ, Φ] and its log-density."""
        out = nets.mlp(params, "xi", torch.cat([obs, guide_action], dim=-1), self.depth, self.act_fn)
        mean, log_std = nets.tanh_gaussian_head(out)
        unit, logp = nets.sample_tanh_gaussian(mean, log_std, noise)
        return self.phi * unit, logp - self.config.act_dim * math.log(self.phi)

    def next_action(self, params, batch, noise, hyper):
        action, entropy = SAC.next_action(self, params, batch, noise, hyper)
        xi, _ = self.perturbation(params, batch["next_obs"], batch["next_ga"], noise["xi_next"])
        perturbed = (batch["next_ga"] + hyper["beta"] * xi).clamp(-1.0, 1.0)
        guided = batch["next_lam"] >= self.config.lambda_threshold
        return torch.where(guided[:, None], perturbed, action), torch.where(guided, 0.0, entropy)

    def xi_loss(self, xi_params, params, batch, noise):
        xi, logp = self.perturbation(xi_params, batch["obs"], batch["ga"], noise["xi"])
        q = self.q_values(params, batch["obs"], (batch["ga"] + xi).clamp(-1.0, 1.0)).min(0).values
        weight = batch["lam"]
        norm = weight.sum().clamp(min=1.0)  # a mean over the states where the guide is trusted
        alpha = params["xlog_alpha"].exp().detach()
        loss = (weight * (alpha * logp - q)).sum() / norm
        return loss, {"loss_xi": loss, "logp_xi": ((weight * logp).sum() / norm).detach()}

    def extra_update(self, params, adam, batch, noise, hyper, step):
        xi_params = {k: v for k, v in params.items() if k.startswith("xi")}
        g, info = self.grad(self.xi_loss)(xi_params, params, batch, noise)
        state = {k: adam[k] for name in xi_params for k in ("m_" + name, "v_" + name)}
        xi_params, xi_adam = adam_step(xi_params, g, state, step, self.config.lr)
        alpha_grad = {"xlog_alpha": -(info["logp_xi"] + self.target_entropy)}
        alpha_state = {k: adam[k] for k in ("m_xlog_alpha", "v_xlog_alpha")}
        alpha, alpha_adam = adam_step({"xlog_alpha": params["xlog_alpha"]}, alpha_grad, alpha_state, step, self.config.lr)
        info["alpha_xi"] = alpha["xlog_alpha"].exp()
        return {**xi_params, **alpha}, {**xi_adam, **alpha_adam}, info

    def guide_actions(self, obs, guide_action, deterministic):
        inputs = np.concatenate([obs, guide_action], axis=-1)
        mean, log_std = nets.numpy_tanh_gaussian(self.params, "xi", inputs, self.depth, self.config.activation)
        if not deterministic:
            mean = mean + np.exp(log_std) * torch.randn(mean.shape, generator=self.generator).numpy()
        xi = self.phi * np.tanh(mean)
        return np.clip(guide_action + self.beta * xi, -1.0, 1.0).astype(np.float32)


AGENTS = {cls.name: cls for cls in (SAC, SAG, NaiveSAG, PIG, PAG, RG)}
#: Agents whose β follows a schedule (and so accept --beta / --delta).
SCHEDULED = {"pig", "pag", "rg"}


def make_agent(name: str, config: SACConfig, schedule: Schedule | None, seed: int, compile: bool = True,
               fuse: int | None = None) -> SAC:
    if name not in AGENTS:
        raise ValueError(f"unknown agent {name!r}; choose from {sorted(AGENTS)}")
    cls = AGENTS[name]
    if name in SCHEDULED:
        if schedule is None:
            raise ValueError(f"agent {name} needs a β schedule")
        return cls(config, schedule, seed=seed, compile=compile, fuse=fuse)
    return cls(config, seed=seed, compile=compile, fuse=fuse)
