"""Running statistics for normalising inputs and rewards, shared by the trainers (PPO, DDPG)."""

from __future__ import annotations

import numpy as np
import torch
from torch import nn


class RunningMeanStd(nn.Module):
    """Mean and (population) variance of everything seen so far, updated a batch at a time.

    Kept as buffers, so they are part of ``state_dict`` and saved with the agent: a policy
    trained on normalised observations is useless without the statistics it saw.
    """

    def __init__(self, shape: tuple[int, ...] = ()):
        super().__init__()
        self.register_buffer("mean", torch.zeros(shape, dtype=torch.float64))
        self.register_buffer("var", torch.ones(shape, dtype=torch.float64))
        self.register_buffer("count", torch.zeros((), dtype=torch.float64))

    @torch.no_grad()
    def update(self, batch: torch.Tensor | np.ndarray) -> None:
        """Fold in a batch of shape (B, *shape) (Chan et al.'s parallel algorithm)."""
        batch = torch.as_tensor(batch, dtype=torch.float64).reshape(-1, *self.mean.shape)
        batch_mean, batch_var, n = batch.mean(0), batch.var(0, unbiased=False), batch.shape[0]
        if self.count == 0:
            self.mean.copy_(batch_mean)
            self.var.copy_(batch_var)
            self.count.fill_(n)
            return
        total = self.count + n
        delta = batch_mean - self.mean
        self.mean += delta * n / total
        m2 = self.var * self.count + batch_var * n + delta**2 * self.count * n / total
        self.var.copy_(m2 / total)
        self.count.copy_(total)

    def normalize(self, x: torch.Tensor, clip: float | None = None, eps: float = 1e-8) -> torch.Tensor:
        """(x - mean) / sqrt(var + eps), clipped to +-clip; float32 like ``x``."""
        out = ((x - self.mean) / torch.sqrt(self.var + eps)).to(torch.float32)
        return out.clamp(-clip, clip) if clip is not None else out
