"""The K-agent engine's generators drawn together: each agent's own numbers in one compiled call.

Every agent of a batch (hybrid.learn.batched) draws from its own ``numpy.random.Generator``, as its
single run would: its epsilon draw each iteration and its replay memory's uniforms (rank-based PER's
``rng.random(batch_size)``). A loop of K such calls costs more than the numbers. Here one numba
function calls each generator's own ``next_double``, numpy's C function for its PCG64 bit generator,
through the bit generator's ctypes interface and on that generator's own state: the numbers, and each
generator's state after them, are those of the same ``rng.random()`` calls in the same order (a test
draws both ways). Without numba, or for another bit generator, the same calls are made one by one.
"""

from __future__ import annotations

import ctypes
import functools
from collections.abc import Callable, Sequence

import numpy as np


@functools.cache  # once a process, on first use
def _draws() -> tuple[int, Callable, Callable] | None:
    """PCG64's next_double address and the two compiled draws calling it (None without numba)."""
    try:
        from numba import njit
    except ImportError:  # numba comes with hybrid[learn]
        return None
    address = ctypes.cast(np.random.PCG64(0).ctypes.next_double, ctypes.c_void_p).value
    next_double = ctypes.CFUNCTYPE(ctypes.c_double, ctypes.c_size_t)(address)

    # not cached: the function's address is this process's
    @njit
    def fill(states, which, out):
        """Row j of ``out`` from generator ``which[j]``, one next_double per element, in order."""
        for j in range(which.shape[0]):
            state = states[which[j]]
            for i in range(out.shape[1]):
                out[j, i] = next_double(state)

    @njit
    def below(states, rates, out):
        """``out[i]``: a draw of generator i below ``rates[i]``, drawn only where the rate is above 0."""
        for i in range(states.shape[0]):
            out[i] = rates[i] > 0 and next_double(states[i]) < rates[i]

    return address, fill, below


class Generators:
    """The agents' generators, in the batch's order: ``generators[i]`` is agent i's. Fewer than
    :attr:`COMPILED_FROM` are drawn one call each (compiling the draws costs a process more than
    they save a handful of agents)."""

    COMPILED_FROM = 8

    def __init__(self, rngs: Sequence[np.random.Generator]):
        self.rngs = list(rngs)
        self._states: np.ndarray | None = None
        draws = _draws() if len(self.rngs) >= self.COMPILED_FROM else None
        if draws is not None:
            address = draws[0]
            if all(
                isinstance(rng.bit_generator, np.random.PCG64)
                and ctypes.cast(rng.bit_generator.ctypes.next_double, ctypes.c_void_p).value == address
                for rng in self.rngs
            ):  # each generator's state, where its next_double reads and writes
                self._states = np.array(
                    [rng.bit_generator.ctypes.state_address for rng in self.rngs], dtype=np.uintp
                )

    def __len__(self) -> int:
        return len(self.rngs)

    def __getitem__(self, i: int) -> np.random.Generator:
        return self.rngs[i]

    def subset(self, which: np.ndarray) -> Generators:
        """The generators ``which``, in that order."""
        out = Generators.__new__(Generators)
        out.rngs = [self.rngs[i] for i in which.tolist()]
        out._states = None if self._states is None else self._states[which]
        return out

    def __getstate__(self) -> dict:
        return {"rngs": self.rngs}  # the states' addresses are this process's

    def __setstate__(self, state: dict) -> None:
        self.__init__(state["rngs"])

    def uniforms(self, out: np.ndarray, which: np.ndarray) -> None:
        """Fill row j of the float64 ``out`` (rows, n) with ``generators[which[j]].random(n)``."""
        if self._states is not None:
            _, fill, _ = _draws()
            fill(self._states, np.asarray(which, dtype=np.int64), out)
            return
        for j, i in enumerate(which.tolist()):
            self.rngs[i].random(out=out[j])

    def below(self, rates: np.ndarray) -> np.ndarray:
        """Each agent's epsilon draw: ``rate > 0 and rng.random() < rate`` (float64 ``rates``, one an agent)."""
        if self._states is not None:
            out = np.empty(len(self.rngs), dtype=bool)
            _, _, below = _draws()
            below(self._states, rates, out)
            return out
        return np.array(
            [rate > 0 and rng.random() < rate for rng, rate in zip(self.rngs, rates.tolist(), strict=True)],
            dtype=bool,
        )
