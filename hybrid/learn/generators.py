"""The K-agent engine's generators drawn together: each agent's own numbers in one compiled call.

Every agent of a batch (hybrid.learn.batched) draws from its own ``numpy.random.Generator``, as its
single run would: its epsilon draw each iteration, its random action's groups (the unmasked choice's
``rng.integers(size)``, :meth:`ActionChooser.random`) and its replay memory's uniforms (rank-based
PER's ``rng.random(batch_size)``). A loop of K such calls costs more than the numbers. Here one numba
function calls each generator's own ``next_double`` or ``next_uint32``, numpy's C functions for its
PCG64 bit generator, through the bit generator's ctypes interface and on that generator's own state:
the numbers, and each generator's state after them, are those of the same calls in the same order
(a test draws both ways). A bounded integer is drawn as numpy's ``Generator.integers`` draws one
below 2**32 (Lemire's multiply-and-reject on 32-bit words: numpy's
``buffered_bounded_lemire_uint32``, written again from its description). Without numba, or for
another bit generator, the same calls are made one by one.
"""

from __future__ import annotations

import ctypes
import functools
from collections.abc import Callable, Sequence

import numpy as np


@functools.cache  # once a process, on first use
def _draws() -> tuple[int, Callable, Callable, Callable] | None:
    """PCG64's next_double address and the three compiled draws calling it and next_uint32 (None
    without numba)."""
    try:
        from numba import njit
    except ImportError:  # numba comes with hybrid[learn]
        return None
    interface = np.random.PCG64(0).ctypes
    address = ctypes.cast(interface.next_double, ctypes.c_void_p).value
    next_double = ctypes.CFUNCTYPE(ctypes.c_double, ctypes.c_size_t)(address)
    next_uint32 = ctypes.CFUNCTYPE(ctypes.c_uint32, ctypes.c_size_t)(
        ctypes.cast(interface.next_uint32, ctypes.c_void_p).value
    )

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

    @njit
    def below_size(state, size):
        """``rng.integers(size)`` for 1 <= size <= 2**32 - 1: none drawn for size 1; else a 32-bit
        word times size, its high half the number, redrawn while its low half falls in the few
        values that would bias it (the threshold (2**32 - size) mod size)."""
        if size == 1:
            return 0
        bound = np.uint64(size)
        product = np.uint64(next_uint32(state)) * bound
        low = product & np.uint64(0xFFFFFFFF)
        if low < bound:
            threshold = (np.uint64(0xFFFFFFFF) - (bound - np.uint64(1))) % bound
            while low < threshold:
                product = np.uint64(next_uint32(state)) * bound
                low = product & np.uint64(0xFFFFFFFF)
        return np.int64(product >> np.uint64(32))

    @njit
    def random_actions(states, rows, sizes, arity, out):
        """Row ``rows[j]`` of ``out`` (zeroed beforehand) a uniform action of generator
        ``rows[j]``: its schema below sizes[0], then each group the schema uses below its size."""
        for j in range(rows.shape[0]):
            i = rows[j]
            schema = below_size(states[i], sizes[0])
            out[i, 0] = schema
            for k in range(1, 1 + arity[schema]):
                out[i, k] = below_size(states[i], sizes[k])

    return address, fill, below, random_actions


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
            _, fill, _, _ = _draws()
            fill(self._states, np.asarray(which, dtype=np.int64), out)
            return
        for j, i in enumerate(which.tolist()):
            self.rngs[i].random(out=out[j])

    def below(self, rates: np.ndarray) -> np.ndarray:
        """Each agent's epsilon draw: ``rate > 0 and rng.random() < rate`` (float64 ``rates``, one an agent)."""
        if self._states is not None:
            out = np.empty(len(self.rngs), dtype=bool)
            _, _, below, _ = _draws()
            below(self._states, rates, out)
            return out
        return np.array(
            [rate > 0 and rng.random() < rate for rng, rate in zip(self.rngs, rates.tolist(), strict=True)],
            dtype=bool,
        )

    def random_actions(self, rows: np.ndarray, sizes: np.ndarray, arity: np.ndarray, out: np.ndarray) -> bool:
        """Row i of ``out`` (K, groups), for each i in ``rows``, the unmasked random action of
        generator i (:meth:`ActionChooser.random` with no mask: the schema below ``sizes[0]``, then
        each group it uses, ``arity[schema]`` of them, below its size), in one compiled call. False
        (and nothing drawn) where they cannot be drawn so: the caller then makes the calls."""
        if self._states is None or not 0 < int(sizes.max()) < 2**32:
            return False
        _, _, _, random_actions = _draws()
        random_actions(self._states, rows, sizes, arity, out)
        return True
