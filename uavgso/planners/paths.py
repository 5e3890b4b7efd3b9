"""Compiled path operators on 6-connected grid paths, shared by mGSO and its metaheuristic baselines.

A path is a 1-D int64 array of flat cell indices starting at the start cell. ``free`` is the flat
free-cell mask, ``shape`` the grid shape. ``mark`` is a scratch int32 array with one entry per cell, all -1
between calls (each function restores it), used for loop removal and common-point search in O(path).
Every random choice draws from the ``numpy.random.Generator`` passed in.

- ``random_walk``: the paper's Algorithm 1 (random free neighbour, at most ``max_nodes``), then loop removal.
- ``guided_walk``: Algorithm 2 (random among the free "viable" neighbours, the at most one move per axis
  that reduces |goal - current| on it; else a random free neighbour, counted; stop at the goal or when the
  count exceeds ``nv_max``), then loop removal. ``keep_p`` optionally keeps the previous direction;
  ``slide`` repeats a non-viable move along an obstacle until the blocked way toward the goal opens.
- ``crossover``: Sect. 3.3 Case 1, toward a better neighbour path, with and without a common point.
- ``mutate``: Sect. 3.3 Case 2, through a random free cell.
- ``straighten``: the local search of the default variant: from each turn point, jump to the farthest later
  turn point reachable by a free straight, L-shaped (or, with ``z_links``, Z-shaped: two turns) shortest
  grid path, when that lowers k1*fuel + k2*turns (+threat) over the changed stretch.
"""

from __future__ import annotations

import numpy as np
from numba import njit

from ..cost import move_axis, move_terms


@njit(cache=True, inline="always")
def _coords(c, shape):
    nyz = shape[1] * shape[2]
    return c // nyz, (c // shape[2]) % shape[1], c % shape[2]


@njit(cache=True, inline="always")
def _stride(axis, shape):
    if axis == 0:
        return shape[1] * shape[2]
    if axis == 1:
        return shape[2]
    return 1


@njit(cache=True)
def _step_ok(c, mv, shape):
    """Whether the move mv (a signed stride) from cell c stays inside the grid."""
    x, y, z = _coords(c, shape)
    xyz = (x, y, z)
    axis = move_axis(mv, shape)
    v = xyz[axis] + (1 if mv > 0 else -1)
    return 0 <= v < shape[axis]


@njit(cache=True)
def _free_neighbours(c, free, shape, out):
    """Write the free 6-neighbours of c into out (in +x,-x,+y,-y,+z,-z order); return their count."""
    x, y, z = _coords(c, shape)
    xyz = (x, y, z)
    k = 0
    for axis in range(3):
        s = _stride(axis, shape)
        v = xyz[axis]
        if v + 1 < shape[axis] and free[c + s]:
            out[k] = c + s
            k += 1
        if v - 1 >= 0 and free[c - s]:
            out[k] = c - s
            k += 1
    return k


@njit(cache=True)
def remove_loops(path, mark):
    """Cut everything between two visits of the same cell (Algorithms 1-2, step 5)."""
    out = np.empty_like(path)
    m = 0
    for k in range(path.shape[0]):
        c = path[k]
        p = mark[c]
        if p >= 0:
            for q in range(p + 1, m):
                mark[out[q]] = -1
            m = p + 1
        else:
            mark[c] = m
            out[m] = c
            m += 1
    for q in range(m):
        mark[out[q]] = -1
    return out[:m].copy()


@njit(cache=True)
def random_walk(free, shape, src, dst, max_nodes, rng, mark):
    """Algorithm 1: random free neighbours until the goal or ``max_nodes`` nodes."""
    buf = np.empty(max_nodes, np.int64)
    nb = np.empty(6, np.int64)
    buf[0] = src
    n = 1
    cur = src
    while cur != dst and n < max_nodes:
        k = _free_neighbours(cur, free, shape, nb)
        if k == 0:
            break
        cur = nb[rng.integers(0, k)]
        buf[n] = cur
        n += 1
    return remove_loops(buf[:n], mark)


@njit(cache=True)
def guided_walk(free, shape, src, dst, nv_max, keep_p, slide, rng, mark):
    """Algorithm 2 from src toward dst; the result may stop short of dst (check its last cell).

    With ``slide`` (default variants), a non-viable move is repeated while it stays free and none of the
    viable moves blocked when it began has come free: the walk slides along the obstacle, like a bug
    algorithm's wall following, instead of stepping back and forth against it. Each sliding step still
    counts as a non-viable step.
    """
    sx, sy, sz = _coords(src, shape)
    gx, gy, gz = _coords(dst, shape)
    cap = abs(gx - sx) + abs(gy - sy) + abs(gz - sz) + 2 * nv_max + 4
    buf = np.empty(cap, np.int64)
    nb = np.empty(6, np.int64)
    viable = np.empty(3, np.int64)
    blocked = np.empty(3, np.int64)
    wanted = np.empty(3, np.int64)  # viable moves that were blocked when the current slide began
    nw = 0
    slide_mv = 0
    buf[0] = src
    n = 1
    cur = src
    last = 0  # last move (signed stride), 0 before the first move
    nv = 0
    goal = (gx, gy, gz)
    while cur != dst and n < cap:
        x, y, z = _coords(cur, shape)
        xyz = (x, y, z)
        kv = 0
        kb = 0
        keep = -1
        for axis in range(3):
            if goal[axis] == xyz[axis]:
                continue
            s = _stride(axis, shape)
            mv = s if goal[axis] > xyz[axis] else -s
            if free[cur + mv]:
                viable[kv] = mv
                if mv == last:
                    keep = kv
                kv += 1
            else:
                blocked[kb] = mv
                kb += 1
        mv = 0
        if slide_mv != 0:
            for q in range(nw):
                for t in range(kv):
                    if viable[t] == wanted[q]:
                        mv = wanted[q]
            if mv == 0 and _step_ok(cur, slide_mv, shape) and free[cur + slide_mv]:
                mv = slide_mv
                nv += 1
            if mv != slide_mv:
                slide_mv = 0  # resumed toward the goal, or the slide ran into a corner
        if mv == 0:
            if kv > 0:
                if keep >= 0 and keep_p > 0.0 and rng.random() < keep_p:
                    mv = viable[keep]
                else:
                    mv = viable[rng.integers(0, kv)]
            else:
                k = _free_neighbours(cur, free, shape, nb)
                if k == 0:
                    break
                mv = nb[rng.integers(0, k)] - cur
                nv += 1
                if slide:
                    slide_mv = mv
                    nw = kb
                    wanted[:kb] = blocked[:kb]
        cur = cur + mv
        last = mv
        buf[n] = cur
        n += 1
        if nv > nv_max:
            break
    return remove_loops(buf[:n], mark)


@njit(cache=True)
def _concat3(a, b, c):
    out = np.empty(a.shape[0] + b.shape[0] + c.shape[0], np.int64)
    out[: a.shape[0]] = a
    out[a.shape[0]: a.shape[0] + b.shape[0]] = b
    out[a.shape[0] + b.shape[0]:] = c
    return out


@njit(cache=True)
def _tail_to_goal(p, free, shape, goal, nv_max, keep_p, slide, rng, mark):
    """p itself if it ends at the goal, else p extended by Algorithm 2 from its last cell."""
    if p[p.shape[0] - 1] == goal:
        return p
    t = guided_walk(free, shape, p[p.shape[0] - 1], goal, nv_max, keep_p, slide, rng, mark)
    return _concat3(p, t[1:], t[:0])


@njit(cache=True)
def crossover(pi, pj, free, shape, start, goal, nv_max, keep_p, slide, n_tries, rng, mark):
    """Case 1: move path i toward the better path j (docs/algorithm.md, "Path operators")."""
    for b in range(pj.shape[0]):
        mark[pj[b]] = b
    na = 0
    ca = np.empty(pi.shape[0], np.int64)
    cb = np.empty(pi.shape[0], np.int64)
    for a in range(pi.shape[0]):
        c = pi[a]
        if c != start and c != goal and mark[c] >= 0:
            ca[na] = a
            cb[na] = mark[c]
            na += 1
    for b in range(pj.shape[0]):
        mark[pj[b]] = -1
    if na > 0:
        k = rng.integers(0, na)
        a, b = ca[k], cb[k]
        r = b if b + 1 > pj.shape[0] - 1 else rng.integers(b + 1, pj.shape[0])
        head = _concat3(pi[:a], pj[b: r + 1], pi[:0])
        return remove_loops(_tail_to_goal(head, free, shape, goal, nv_max, keep_p, slide, rng, mark), mark)
    j_arrives = pj[pj.shape[0] - 1] == goal
    for _ in range(n_tries):
        a = rng.integers(0, pi.shape[0])
        b = rng.integers(0, pj.shape[0])
        conn = guided_walk(free, shape, pi[a], pj[b], nv_max, keep_p, slide, rng, mark)
        if conn[conn.shape[0] - 1] != pj[b]:
            continue
        if j_arrives:
            new = _concat3(pi[:a], conn, pj[b + 1:])
        else:
            new = _tail_to_goal(_concat3(pi[:a], conn, pi[:0]), free, shape, goal, nv_max, keep_p, slide, rng, mark)
        return remove_loops(new, mark)
    return pi.copy()


@njit(cache=True)
def random_free_cell(free, rng):
    n = free.shape[0]
    for _ in range(10000):
        c = rng.integers(0, n)
        if free[c]:
            return c
    return -1


@njit(cache=True)
def mutate(pi, free, shape, goal, nv_max, keep_p, slide, n_tries, rng, mark):
    """Case 2: connect a random point of the path to a random free cell, then continue to the goal."""
    a = rng.integers(0, max(pi.shape[0] - 1, 1))
    for _ in range(n_tries):
        q = random_free_cell(free, rng)
        if q < 0:
            break
        conn = guided_walk(free, shape, pi[a], q, nv_max, keep_p, slide, rng, mark)
        if conn[conn.shape[0] - 1] == q:
            head = _concat3(pi[:a], conn, pi[:0])
            return remove_loops(_tail_to_goal(head, free, shape, goal, nv_max, keep_p, slide, rng, mark), mark)
    head = pi[: a + 1].copy()
    return remove_loops(_tail_to_goal(head, free, shape, goal, nv_max, keep_p, slide, rng, mark), mark)


@njit(cache=True)
def _window_cost(cells, m, prev_axis, shape, step, weights, threat):
    """k1*fuel + k2*turns + k_threat*threat over the moves of cells[:m], entering along prev_axis."""
    length, turns, thr = move_terms(cells, m, prev_axis, shape, step, threat)
    fuel = float(m - 1) if weights[4] > 0.5 else length
    return weights[0] * fuel + weights[1] * turns + weights[3] * thr


@njit(cache=True)
def _leg(a, b, axis, free, shape, buf, m):
    """Append the straight cells after a up to b along axis to buf[m:]; return new m, or -1 if blocked."""
    s = _stride(axis, shape)
    d = s if b > a else -s
    c = a
    while c != b:
        c += d
        if not free[c]:
            return -1
        buf[m] = c
        m += 1
    return m


@njit(cache=True)
def _manhattan_link(a, b, order, free, shape, buf):
    """Cells from a to b moving along the axes in ``order`` (those that differ); count, or -1 if blocked."""
    ax_, ay_, az_ = _coords(a, shape)
    bx_, by_, bz_ = _coords(b, shape)
    src = (ax_, ay_, az_)
    dst = (bx_, by_, bz_)
    buf[0] = a
    m = 1
    cur = a
    for t in range(order.shape[0]):
        axis = order[t]
        if src[axis] == dst[axis]:
            continue
        s = _stride(axis, shape)
        nxt = cur + (dst[axis] - src[axis]) * s
        m = _leg(cur, nxt, axis, free, shape, buf, m)
        if m < 0:
            return -1
        cur = nxt
    return m


@njit(cache=True)
def _free_run(a, axis, sign, limit, free, shape):
    """How many cells from a along axis*sign are free, up to limit."""
    s = _stride(axis, shape) * sign
    c = a
    for t in range(limit):
        c += s
        if not free[c]:
            return t
    return limit


@njit(cache=True)
def _z_link(a, b, u, v, free, shape, buf):
    """Cells of a free Z-shaped link a -> b: along u by t, all of v, the rest of u (two turns); -1 if none.

    The v-leg goes at the first u position t (0 < t < |du|) where both u-legs and the v-leg are free.
    """
    src = _coords(a, shape)
    dst = _coords(b, shape)
    du = dst[u] - src[u]
    dv = dst[v] - src[v]
    su = 1 if du > 0 else -1
    sv = 1 if dv > 0 else -1
    nu, nv = abs(du), abs(dv)
    if nu < 2 or nv == 0:
        return -1
    reach_a = _free_run(a, u, su, nu, free, shape)
    reach_b = _free_run(b, u, -su, nu, free, shape)
    stu = _stride(u, shape) * su
    stv = _stride(v, shape) * sv
    for t in range(max(1, nu - reach_b), min(nu - 1, reach_a) + 1):
        c = a + t * stu
        if _free_run(c, v, sv, nv, free, shape) < nv:
            continue
        m = 0
        buf[m] = a
        m += 1
        cur = a
        for _ in range(t):
            cur += stu
            buf[m] = cur
            m += 1
        for _ in range(nv):
            cur += stv
            buf[m] = cur
            m += 1
        for _ in range(nu - t):
            cur += stu
            buf[m] = cur
            m += 1
        return m
    return -1


@njit(cache=True)
def straighten(path, free, shape, step, weights, threat, z_links):
    """One greedy pass of the straightening local search (see module docstring)."""
    n = path.shape[0]
    if n < 3:
        return path.copy()
    nodes = weights[4] > 0.5
    # Prefix sums over the original path, so the cost of any stretch of it is O(1).
    axes = np.empty(n - 1, np.int64)
    fuel = np.zeros(n)
    thr = np.zeros(n)
    turns = np.zeros(n, np.int64)  # turns[k]: turns at interior points 1..k
    for k in range(1, n):
        ax = move_axis(path[k] - path[k - 1], shape)
        axes[k - 1] = ax
        fuel[k] = fuel[k - 1] + (1.0 if nodes else step[ax])
        thr[k] = thr[k - 1] + 0.5 * step[ax] * (threat[path[k]] + threat[path[k - 1]])
    for k in range(1, n - 1):
        turns[k] = turns[k - 1] + (axes[k] != axes[k - 1])
    turns[n - 1] = turns[n - 2]
    tp = np.empty(n, np.int64)
    nt = 1
    tp[0] = 0
    for k in range(1, n - 1):
        if axes[k - 1] != axes[k]:
            tp[nt] = k
            nt += 1
    tp[nt] = n - 1
    nt += 1
    out = np.empty(n + 8, np.int64)
    cand = np.empty(n + 8, np.int64)
    best = np.empty(n + 8, np.int64)
    orders = np.array([[0, 1, 2], [1, 0, 2], [0, 2, 1], [2, 0, 1], [1, 2, 0], [2, 1, 0]], np.int64)
    pair_orders = np.empty((2, 3), np.int64)
    unit = np.empty(3)
    for ax in range(3):
        unit[ax] = 1.0 if nodes else step[ax]
    out[0] = path[0]
    m = 1
    prev_axis = -1
    i = 0
    while i < nt - 1:
        accepted = False
        a = path[tp[i]]
        ac = _coords(a, shape)
        for j in range(nt - 1, i + 1, -1):
            b = path[tp[j]]
            bc = _coords(b, shape)
            ndiff = 0
            lower = 0.0
            for ax in range(3):
                if ac[ax] != bc[ax]:
                    ndiff += 1
                    lower += abs(bc[ax] - ac[ax]) * unit[ax]
            s0 = tp[i]
            after = tp[j] + 1
            e = after if after < n else n - 1
            junction = 1 if (prev_axis >= 0 and prev_axis != axes[s0]) else 0
            old_cost = (weights[0] * (fuel[e] - fuel[s0]) + weights[3] * (thr[e] - thr[s0])
                        + weights[1] * (turns[e - 1] - turns[s0] + junction))
            if weights[0] * lower + weights[1] * (ndiff - 1) >= old_cost - 1e-9:
                continue  # no shortest link can beat the stretch it would replace
            if ndiff == 2:  # the two L orders (and Z roles) of the two differing axes
                k = 0
                for ax in range(3):
                    if ac[ax] != bc[ax]:
                        pair_orders[0, k] = ax
                        pair_orders[1, 1 - k] = ax
                        k += 1
                    else:
                        pair_orders[0, 2] = ax
                        pair_orders[1, 2] = ax
            best_cost = old_cost - 1e-9
            best_m = -1
            n_l = 1 if ndiff == 1 else (2 if ndiff == 2 else 6)
            n_z = 2 if (z_links and ndiff == 2) else 0
            for o in range(n_l + n_z):
                if ndiff == 2 and o < 2:
                    mm = _manhattan_link(a, b, pair_orders[o], free, shape, cand)
                elif o < n_l:
                    mm = _manhattan_link(a, b, orders[o], free, shape, cand)
                else:
                    mm = _z_link(a, b, pair_orders[o - 2, 0], pair_orders[o - 2, 1], free, shape, cand)
                if mm < 0:
                    continue
                if after < n:
                    cand[mm] = path[after]
                cm = mm + (1 if after < n else 0)
                c = _window_cost(cand, cm, prev_axis, shape, step, weights, threat)
                if c < best_cost:
                    best_cost = c
                    best_m = mm
                    best[:mm] = cand[:mm]
            if best_m > 0:
                out[m: m + best_m - 1] = best[1:best_m]
                m += best_m - 1
                i = j
                accepted = True
                break
        if not accepted:
            seg = path[tp[i] + 1: tp[i + 1] + 1]
            out[m: m + seg.shape[0]] = seg
            m += seg.shape[0]
            i += 1
        if m >= 2:
            prev_axis = move_axis(out[m - 1] - out[m - 2], shape)
    return out[:m].copy()


@njit(cache=True)
def hausdorff_matrix(pts, offsets, known):
    """Symmetric Hausdorff distances between point sets pts[offsets[i]:offsets[i+1]] (early-break scan).

    Entries of ``known`` that are >= 0 are taken as already computed (pairs of unchanged paths).
    """
    n = offsets.shape[0] - 1
    d = known.copy()
    for i in range(n):
        for j in range(i + 1, n):
            if d[i, j] >= 0.0:
                continue
            h = 0.0
            for (p, q) in ((i, j), (j, i)):
                a0, a1 = offsets[p], offsets[p + 1]
                b0, b1 = offsets[q], offsets[q + 1]
                la, lb = a1 - a0, b1 - b0
                for ka in range(la):
                    start = b0 + (ka * lb) // la
                    cmin = np.inf
                    for t in range(2 * lb):
                        # scan outward from the proportional position: near points come first
                        off = (t + 1) // 2
                        kb = start + off if t % 2 == 0 else start - off
                        if kb < b0 or kb >= b1:
                            continue
                        dx = pts[a0 + ka, 0] - pts[kb, 0]
                        dy = pts[a0 + ka, 1] - pts[kb, 1]
                        dz = pts[a0 + ka, 2] - pts[kb, 2]
                        dd = dx * dx + dy * dy + dz * dz
                        if dd < cmin:
                            cmin = dd
                            if cmin <= h:
                                break
                    if cmin > h:
                        h = cmin
            d[i, j] = d[j, i] = np.sqrt(h)
    return d
