"""Fixed-capacity ring buffers of stamped rows: the live detector's bounded history."""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike, NDArray

from screw_calib.core.kinematics import FloatArray


class RingBuffer:
    """
    Fixed-capacity history of stamped rows; the oldest rows are overwritten.

    Parameters
    ----------
    capacity : int
        Rows kept.
    width : int
        Values per row.

    """

    def __init__(self, capacity: int, width: int) -> None:
        """
        Preallocate the storage: memory is fixed from here on.

        The arrays are written once here, so their pages are resident from the start: the
        process's memory does not creep up while the ring fills (np.zeros alone maps pages
        lazily, which looked like a leak in a soak test).

        """
        if capacity < 2:
            raise ValueError(f'capacity: expected at least 2 rows, got {capacity}')
        self.capacity = int(capacity)
        self.width = int(width)
        self._stamps = np.empty(self.capacity, dtype=np.int64)
        self._stamps.fill(0)
        self._values = np.empty((self.capacity, self.width))
        self._values.fill(0.0)
        self._next = 0
        self.size = 0
        self.total = 0

    def push(self, stamp_ns: int, values: ArrayLike) -> None:
        """Append one row (the caller guarantees increasing stamps)."""
        self._stamps[self._next] = stamp_ns
        self._values[self._next] = values
        self._next = (self._next + 1) % self.capacity
        self.size = min(self.size + 1, self.capacity)
        self.total += 1

    def push_many(self, stamps_ns: NDArray[np.int64], values: FloatArray) -> None:
        """Append rows in order (only the last ``capacity`` of a long batch are kept)."""
        count = int(stamps_ns.shape[0])
        if count == 0:
            return
        keep = min(count, self.capacity)
        index = (self._next + np.arange(count - keep, count)) % self.capacity
        self._stamps[index] = stamps_ns[count - keep:]
        self._values[index] = values[count - keep:]
        self._next = (self._next + count) % self.capacity
        self.size = min(self.size + count, self.capacity)
        self.total += count

    @property
    def oldest_ns(self) -> int | None:
        """Stamp of the oldest row kept, or None when empty."""
        if self.size == 0:
            return None
        return int(self._stamps[(self._next - self.size) % self.capacity])

    @property
    def newest_ns(self) -> int | None:
        """Stamp of the newest row, or None when empty."""
        if self.size == 0:
            return None
        return int(self._stamps[(self._next - 1) % self.capacity])

    @property
    def nbytes(self) -> int:
        """Bytes of storage held (fixed at construction)."""
        return int(self._stamps.nbytes + self._values.nbytes)

    def _segments(self) -> list[tuple[int, int]]:
        """Index ranges of the kept rows in the storage, oldest first (one, or two if wrapped)."""
        start = (self._next - self.size) % self.capacity
        if start + self.size <= self.capacity:
            return [(start, start + self.size)]
        return [(start, self.capacity), (0, self._next)]

    def _row_ranges(self, start_ns: int, end_ns: int) -> list[tuple[int, int]]:
        """Storage index ranges of the rows with ``start_ns <= stamp <= end_ns``, oldest first."""
        ranges = []
        for first, last in self._segments():
            segment = self._stamps[first:last]
            ranges.append((first + int(np.searchsorted(segment, start_ns, side='left')),
                           first + int(np.searchsorted(segment, end_ns, side='right'))))
        return ranges

    def window(self, start_ns: int, end_ns: int) -> tuple[NDArray[np.int64], FloatArray]:
        """
        Copy of the rows with ``start_ns <= stamp <= end_ns``, oldest first.

        Only the window is copied (the ring is searched in place).

        Returns
        -------
        stamps : numpy.ndarray of int64, shape (k,)
        values : numpy.ndarray, shape (k, width)

        """
        ranges = self._row_ranges(start_ns, end_ns)
        return (np.concatenate([self._stamps[a:b] for a, b in ranges]),
                np.concatenate([self._values[a:b] for a, b in ranges]))

    def column_window(self, start_ns: int, end_ns: int,
                      column: int) -> tuple[NDArray[np.int64], FloatArray]:
        """
        Copy of one column of the rows with ``start_ns <= stamp <= end_ns``, oldest first.

        Returns
        -------
        stamps : numpy.ndarray of int64, shape (k,)
        values : numpy.ndarray, shape (k,)

        """
        ranges = self._row_ranges(start_ns, end_ns)
        return (np.concatenate([self._stamps[a:b] for a, b in ranges]),
                np.concatenate([self._values[a:b, column] for a, b in ranges]))

    def holds_since(self, stamp_ns: int) -> bool:
        """Tell whether every row from ``stamp_ns`` on is still kept (none overwritten)."""
        return self.total <= self.size or (self.oldest_ns or stamp_ns) <= stamp_ns
