"""An indexed binary min-heap for the compiled graph searches, ordered by a lexicographic key pair (and
the walk back along their predecessor arrays, ``pred_path``).

The heap lives in arrays the calling kernel allocates, so it needs no objects: ``kp``/``ks`` hold the
primary/secondary key of each heap slot, ``item`` the item (a state index) in that slot, and ``pos[item]``
its slot (``-1``: never queued; ``CLOSED``: popped for good). ``kp`` may be int64 (exact costs) or float64.
A key pair (p, s) orders before (p', s') when p < p', or p == p' and s < s'. Indexing gives decrease-key,
so the heap never holds an item twice and its capacity is the number of items. Standard textbook structure
(e.g. Cormen et al., "Introduction to Algorithms", ch. 6).
"""

from __future__ import annotations

import numpy as np
from numba import njit

CLOSED = -2


@njit(cache=True, inline="always")
def _less(kp, ks, i, j):
    return kp[i] < kp[j] or (kp[i] == kp[j] and ks[i] < ks[j])


@njit(cache=True, inline="always")
def _swap(kp, ks, item, pos, i, j):
    kp[i], kp[j] = kp[j], kp[i]
    ks[i], ks[j] = ks[j], ks[i]
    item[i], item[j] = item[j], item[i]
    pos[item[i]] = i
    pos[item[j]] = j


@njit(cache=True)
def _sift_up(kp, ks, item, pos, i):
    while i > 0:
        parent = (i - 1) >> 1
        if not _less(kp, ks, i, parent):
            break
        _swap(kp, ks, item, pos, i, parent)
        i = parent


@njit(cache=True)
def _sift_down(kp, ks, item, pos, i, size):
    while True:
        left = 2 * i + 1
        if left >= size:
            break
        best = left
        right = left + 1
        if right < size and _less(kp, ks, right, left):
            best = right
        if not _less(kp, ks, best, i):
            break
        _swap(kp, ks, item, pos, i, best)
        i = best


@njit(cache=True)
def heap_set(kp, ks, item, pos, size, x, key_p, key_s):
    """Queue item ``x`` with key (key_p, key_s), or lower its key if queued; return the new size.

    The caller only lowers keys (it relaxes on strict improvement) and never re-queues a CLOSED item.
    """
    slot = pos[x]
    if slot < 0:
        slot = size
        size += 1
        item[slot] = x
        pos[x] = slot
    kp[slot] = key_p
    ks[slot] = key_s
    _sift_up(kp, ks, item, pos, slot)
    return size


@njit(cache=True)
def heap_pop(kp, ks, item, pos, size):
    """Remove the minimum; return (item, new size). The item is marked CLOSED. ``size`` must be > 0."""
    x = item[0]
    size -= 1
    if size > 0:
        _swap(kp, ks, item, pos, 0, size)
        _sift_down(kp, ks, item, pos, 0, size)
    pos[x] = CLOSED
    return x, size


@njit(cache=True)
def pred_path(pred, start, goal):
    """The path start -> goal following ``pred`` back from the goal."""
    n = 1
    c = goal
    while c != start:
        c = pred[c]
        n += 1
    path = np.empty(n, np.int64)
    c = goal
    for k in range(n - 1, -1, -1):
        path[k] = c
        if k > 0:
            c = pred[c]
    return path
