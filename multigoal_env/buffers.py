"""An output array that the vector environment fills again once no one else holds it.

At N = 8192 the observation is an 852 kB array, new on every step. Freed a step later, it is
returned to the operating system by the C allocator (glibc trims the top of its heap once more
than about twice the largest block freed lies unused there), and the next one is mapped in again,
page by page: 130 to 175 minor page faults a step at N = 8192 on this project's machines
(``python -m benchmarks.throughput`` prints them now: 0).

:class:`RecycledArray` hands the same array out again instead, but only when no other object
refers to it: every view of it (a slice, its transpose, ``np.asarray``), every buffer export
(``memoryview``, ``torch.from_numpy``) and every container a caller keeps it in holds a reference
to the array, so a reference count of the holder's own alone means that nothing outside can see
what is written next. That holds for an array that owns its memory (NumPy points a view at the
memory's owner): only arrays made here are handed out again, and a copy of the holder (a pickled
environment) starts with none. A caller that keeps an observation keeps it unchanged; the
environment then allocates a new one, as it always did.
"""

from __future__ import annotations

import sys

import numpy as np

__all__ = ["RecycledArray"]


def _references(pool: list[np.ndarray]) -> list[int]:
    """``sys.getrefcount`` of each array of ``pool``, counted the one way :meth:`RecycledArray.take`
    and the calibration below both use."""
    return [sys.getrefcount(array) for array in pool]


_OWN_REFERENCES = _references([np.empty(0)])[0]
"""What :func:`_references` counts for an array that only its pool refers to (the pool's list,
the loop's name and the call's argument: 3 on CPython 3.10 to 3.13). Measured here rather than
written down, so that an interpreter that counts its own references differently (newer ones
borrow some) cannot make a held array look free."""


class RecycledArray:
    """Arrays of one dtype, each handed out again once only this holder refers to it.

    Two are kept, so that a loop that holds the last observation while it steps (``obs, ... =
    env.step(policy(obs))``) is handed the one before it.

    :param dtype: the arrays' dtype.
    :param keep: how many arrays to keep.

    >>> holder = RecycledArray(np.float32)
    >>> a = holder.take((2, 3))
    >>> a is holder.take((2, 3))  # `a` is still held here: another one
    False
    """

    def __init__(self, dtype: type | np.dtype, keep: int = 2) -> None:
        self.dtype = np.dtype(dtype)
        self.keep = keep
        self._pool: list[np.ndarray] = []

    def __getstate__(self) -> dict:
        # The kept arrays are a cache: a copy starts with none (unpickled, an array would not own
        # its memory, and a view of it would refer to the pickle's buffer instead).
        return {"dtype": self.dtype, "keep": self.keep, "_pool": []}

    def take(self, shape: tuple[int, ...]) -> np.ndarray:
        """An uninitialised C-ordered array of ``shape``: a kept one that no one else refers to
        (the caller must write every entry), else a new one, kept in place of the oldest."""
        pool = self._pool
        for array, references in zip(pool, _references(pool)):
            # (An array that does not own its memory is never handed out again: a view of it
            # refers to the memory's owner, not to it, and would not be counted.)
            if array.shape == shape and array.flags.owndata and references <= _OWN_REFERENCES:
                return array
        array = np.empty(shape, dtype=self.dtype)
        self._pool = [*self._pool[-(self.keep - 1) :], array] if self.keep > 1 else [array]
        return array
