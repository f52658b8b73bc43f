"""Spaces with the attributes of gymnasium's (gymnasium is not a dependency of remarl).

``Discrete(n)`` has ``n``, ``start``, ``shape == ()``, ``dtype`` int64; ``Box`` has ``low``,
``high``, ``shape``, ``dtype``. Both have ``sample(mask=None)``, ``contains(x)`` and ``seed(s)``.
"""

import numpy as np


class Space:
    def __init__(self, shape, dtype, seed=None):
        self.shape = tuple(shape)
        self.dtype = np.dtype(dtype)
        self._np_random = np.random.default_rng(seed)

    def seed(self, seed=None):
        self._np_random = np.random.default_rng(seed)
        return [seed]

    @property
    def np_random(self):
        return self._np_random

    def __contains__(self, x):
        return self.contains(x)


class Discrete(Space):
    """Actions ``start .. start + n - 1`` (gymnasium.spaces.Discrete)."""

    def __init__(self, n, seed=None, start=0):
        super().__init__((), np.int64, seed)
        self.n = int(n)
        self.start = int(start)

    def sample(self, mask=None):
        """A uniform action, or a uniform one among those where ``mask`` (int8/bool, shape (n,)) is set."""
        if mask is None:
            return int(self.start + self._np_random.integers(self.n))
        mask = np.asarray(mask)
        allowed = np.flatnonzero(mask)
        if mask.shape != (self.n,) or allowed.size == 0:
            raise ValueError(f"Discrete.sample: mask has shape {mask.shape} and {allowed.size} allowed actions; "
                             f"expected shape ({self.n},) with at least one")
        return int(self.start + self._np_random.choice(allowed))

    def contains(self, x):
        if isinstance(x, (np.ndarray, np.generic)):
            if x.shape != () or x.dtype.kind not in "iu":
                return False
            x = int(x)
        elif not isinstance(x, int) or isinstance(x, bool):
            return False
        return self.start <= x < self.start + self.n

    def __repr__(self):
        return f"Discrete({self.n})"

    def __eq__(self, other):
        return isinstance(other, Discrete) and (self.n, self.start) == (other.n, other.start)


class Box(Space):
    """Real vectors in ``[low, high]`` (gymnasium.spaces.Box)."""

    def __init__(self, low, high, shape=None, dtype=np.float32, seed=None):
        if shape is None:
            shape = np.shape(low)
        super().__init__(shape, dtype, seed)
        self.low = np.broadcast_to(np.asarray(low, dtype=self.dtype), self.shape).copy()
        self.high = np.broadcast_to(np.asarray(high, dtype=self.dtype), self.shape).copy()

    def sample(self, mask=None):
        """Uniform where both bounds are finite, standard normal where neither is (as gymnasium)."""
        lo, hi = self.low.astype(np.float64), self.high.astype(np.float64)
        finite = np.isfinite(lo) & np.isfinite(hi)
        x = self._np_random.standard_normal(self.shape)
        x[finite] = self._np_random.uniform(lo[finite], hi[finite])
        return x.astype(self.dtype)

    def contains(self, x):
        x = np.asarray(x)
        return x.shape == self.shape and bool(np.all(x >= self.low) and np.all(x <= self.high))

    def __repr__(self):
        return f"Box({self.low.min()}, {self.high.max()}, {self.shape}, {self.dtype})"

    def __eq__(self, other):
        return (isinstance(other, Box) and self.shape == other.shape and self.dtype == other.dtype
                and np.array_equal(self.low, other.low) and np.array_equal(self.high, other.high))
