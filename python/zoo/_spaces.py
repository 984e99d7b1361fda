"""zoo's spaces as Gymnasium spaces, and values between the two."""

from __future__ import annotations

from typing import Any

import numpy as np
from gymnasium import spaces


def to_space(desc: tuple) -> spaces.Space:
    """``("box", low, high)`` or ``("discrete", n)`` (from ``zoo._zoo``) as a Gymnasium space."""
    if desc[0] == "box":
        low = np.asarray(desc[1], dtype=np.float32)
        high = np.asarray(desc[2], dtype=np.float32)
        return spaces.Box(low=low, high=high, dtype=np.float32)
    if desc[0] == "discrete":
        return spaces.Discrete(int(desc[1]))
    raise ValueError(f"unknown zoo space {desc!r}")


def flat_dim(space: spaces.Space) -> int:
    """Floats a value of ``space`` takes in zoo's flat buffers (one for a discrete index)."""
    return 1 if isinstance(space, spaces.Discrete) else int(np.prod(space.shape))


def to_value(space: spaces.Space, flat: np.ndarray) -> Any:
    """An observation from its flat float32 buffer (a discrete one as an ``np.int64``)."""
    if isinstance(space, spaces.Discrete):
        return np.int64(flat[0])
    return flat


def to_flat(space: spaces.Space, value: Any, out: np.ndarray, who: str) -> None:
    """Writes an action into zoo's flat float32 buffer ``out``, checking it lies in ``space``."""
    if isinstance(space, spaces.Discrete):
        a = np.asarray(value)
        if a.size != 1 or not np.issubdtype(a.dtype, np.integer) and a.reshape(()) != np.round(a):
            raise ValueError(f"{who}: expected an integer action in [0, {space.n}), got {value!r}")
        if not 0 <= int(a.reshape(())) < space.n:
            raise ValueError(f"{who}: action {int(a.reshape(()))} is outside [0, {space.n})")
        out[0] = float(a.reshape(()))
        return
    a = np.asarray(value, dtype=np.float32)
    if a.size != out.size:
        raise ValueError(f"{who}: expected an action of shape {space.shape}, got shape {a.shape}")
    out[:] = a.reshape(-1)
