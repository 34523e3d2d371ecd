"""Fixed-capacity sample buffers for discriminator inputs (agent replay and demo pool).

Before the buffer is full every stored row is kept; afterwards each new row is kept with probability
`keep_prob` and overwrites the oldest slot (ASE `_store_replay_amp_obs`). With keep_prob = 1 it is a FIFO.
"""

from __future__ import annotations

import numpy as np
import torch

from physhsi.errors import DataError


class SampleBuffer:
    """Rows of dimension `dim` (float32) on `device`; sampling and subsampling use a numpy Generator."""

    def __init__(self, capacity: int, dim: int, keep_prob: float, device: str | torch.device = "cpu") -> None:
        if capacity <= 0:
            raise ValueError(f"buffer capacity must be positive, got {capacity}")
        self.capacity = capacity
        self.dim = dim
        self.keep_prob = keep_prob
        self.data = torch.zeros((capacity, dim), dtype=torch.float32, device=device)
        self.size = 0
        self.head = 0  # next slot to overwrite

    def __len__(self) -> int:
        return self.size

    def store(self, rows: torch.Tensor, rng: np.random.Generator) -> int:
        """Stores rows [N, dim] (subsampled by keep_prob once full); returns how many were kept."""
        rows = rows.detach().reshape(-1, self.dim).to(self.data)
        free = self.capacity - self.size
        fill, rest = rows[:free], rows[free:]
        if len(fill):
            self.data[self.size : self.size + len(fill)] = fill
            self.size += len(fill)
        if len(rest) and self.keep_prob < 1.0:
            mask = torch.from_numpy(rng.random(len(rest)) < self.keep_prob).to(rows.device)
            rest = rest[mask]
        rest = rest[-self.capacity :]  # only the last `capacity` rows can survive one store
        if len(rest):
            idx = (self.head + torch.arange(len(rest), device=self.data.device)) % self.capacity
            self.data[idx] = rest
            self.head = int((self.head + len(rest)) % self.capacity)
        return len(fill) + len(rest)

    def sample(self, n: int, rng: np.random.Generator) -> torch.Tensor:
        """Returns n rows [n, dim] drawn uniformly with replacement; an empty buffer gives [0, dim]."""
        if self.size == 0:
            return self.data[:0]
        idx = torch.from_numpy(rng.integers(0, self.size, size=n)).to(self.data.device)
        return self.data[idx]

    def state_dict(self) -> dict[str, torch.Tensor | int]:
        """Returns the filled rows (CPU tensor) and the cursor, enough to restore the buffer exactly."""
        return {"data": self.data[: self.size].cpu().clone(), "head": self.head, "size": self.size}

    def load_state_dict(self, state: dict[str, torch.Tensor | int]) -> None:
        """Restores a `state_dict`; raises DataError if it does not fit this buffer's shape."""
        data, size, head = state["data"], state["size"], state["head"]
        if not isinstance(data, torch.Tensor) or not isinstance(size, int) or not isinstance(head, int):
            raise DataError("sample buffer state: expected tensor 'data' and int 'size'/'head'")
        if data.shape != (size, self.dim) or size > self.capacity or not 0 <= head < self.capacity:
            raise DataError(
                f"sample buffer state: data {list(data.shape)}, size {size}, head {head} do not fit "
                f"capacity {self.capacity} x dim {self.dim}"
            )
        self.data.zero_()
        self.data[:size] = data.to(self.data)
        self.size, self.head = size, head
