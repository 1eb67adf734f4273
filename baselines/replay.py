"""A replay buffer that also stores the guide's outputs for s and s'.

Why store λ and a_g rather than recompute them on sampling: a guide is a pure function of
the observation, so the stored values are exactly what recomputation would give; the
trainer evaluates the guide once per environment step anyway (the acting policy needs
λ(s) and a_g(s), and s' of one step is s of the next), so storing costs no extra guide
call, while recomputing would cost two batched guide calls per update — expensive for a
trained (MLP) guide, and the update is the hot path.  The price is 2·(|A| + 1) floats
per transition.

Storage is one numpy array, a row per transition (cheap per-step writes), with a torch
view of the same memory: a batch is one gather of rows, split into per-field views.
"""

from __future__ import annotations

import numpy as np
import torch

FIELDS = ("obs", "act", "rew", "next_obs", "done", "lam", "ga", "next_lam", "next_ga")


class ReplayBuffer:
    def __init__(self, obs_dim: int, act_dim: int, capacity: int):
        if capacity < 1:
            raise ValueError(f"replay capacity must be positive, got {capacity}")
        widths = {
            "obs": obs_dim, "act": act_dim, "rew": 0, "next_obs": obs_dim, "done": 0,
            "lam": 0, "ga": act_dim, "next_lam": 0, "next_ga": act_dim,
        }
        # One row per transition, every field a column range of it: sampling a batch is
        # one gather of whole rows, then free views per field.
        self.capacity = capacity
        self._columns, start = {}, 0
        for name in FIELDS:
            width = widths[name]
            self._columns[name] = (start, max(width, 1), width == 0)
            start += max(width, 1)
        self._rows = np.zeros((capacity, start), dtype=np.float32)
        self._rows_t = torch.from_numpy(self._rows)
        self.data = {k: self._field(self._rows, k) for k in FIELDS}  # numpy views, for writes
        self.total = 0  # transitions ever added; the write position is total % capacity

    def _field(self, rows, name):
        start, width, scalar = self._columns[name]
        return rows[:, start] if scalar else rows[:, start:start + width]

    def __len__(self) -> int:
        return min(self.total, self.capacity)

    def add(self, obs, act, rew, next_obs, done, lam, ga, next_lam, next_ga) -> None:
        i = self.total % self.capacity
        d = self.data
        d["obs"][i] = obs
        d["act"][i] = act
        d["rew"][i] = rew
        d["next_obs"][i] = next_obs
        d["done"][i] = done
        d["lam"][i] = lam
        d["ga"][i] = ga
        d["next_lam"][i] = next_lam
        d["next_ga"][i] = next_ga
        self.total += 1

    def sample(self, batch_size: int, rng: np.random.Generator) -> dict[str, torch.Tensor]:
        rows = self._rows_t[torch.from_numpy(rng.integers(0, len(self), size=batch_size))]
        return {k: self._field(rows, k) for k in FIELDS}

    # --- checkpoints: the transitions added since a given count --------------------
    def since(self, start_total: int) -> dict[str, np.ndarray]:
        """The transitions added after ``start_total`` (must still be in the buffer)."""
        n = self.total - start_total
        if n > self.capacity:
            raise ValueError("requested transitions have already been overwritten")
        idx = np.arange(start_total, self.total) % self.capacity
        return {k: v[idx] for k, v in self.data.items()}

    def restore(self, chunks: list[dict[str, np.ndarray]], total: int) -> None:
        """Refill from the last chunks of transitions, ending at ``total`` added overall.

        Writing them back at the positions they had reproduces the buffer exactly.
        """
        n = sum(len(c["rew"]) for c in chunks)
        if n < min(total, self.capacity):
            raise ValueError(f"restore needs the last {min(total, self.capacity)} transitions, got {n}")
        self.total = total - n
        for chunk in chunks:
            idx = np.arange(self.total, self.total + len(chunk["rew"])) % self.capacity
            for k in FIELDS:
                self.data[k][idx] = chunk[k]
            self.total += len(chunk["rew"])
