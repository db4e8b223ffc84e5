"""Batched ORCA (optimal reciprocal collision avoidance), bit-compatible with RVO2.

`compute_velocities` solves B independent scenes of N agents in one compiled call. It follows
RVO2 (the C++ library behind pyrvo) operation by operation in float32: obstacle lines first
(RVO2's line construction for each wall edge, nearest edge first, wall segments split by RVO2's
obstacle tree exactly as RVO2 splits them), then agent lines by ascending distance, then RVO2's
linear programs 1-3. The same inputs give the same float32 velocities as `RVOSimulator.do_step`.

Agents whose `mask` is False take no part: they are neither solved nor seen by others.
"""

from __future__ import annotations

from functools import lru_cache
from typing import NamedTuple

import numba as nb
import numpy as np

__all__ = ["OrcaParams", "ObstacleSet", "build_obstacles", "compute_velocities"]

F32 = np.float32
EPS = F32(1e-5)  # RVO_EPSILON
ZERO = F32(0.0)
HALF = F32(0.5)
ONE = F32(1.0)
INF32 = F32(np.inf)
# The kernels allocate nothing (buffers come from `workspace`), so they run without numba's
# reference counting, which otherwise costs a third of the time in these small loops.
# Division by zero follows IEEE (error_model="numpy"), as RVO2's C++ does.
_KERNEL = dict(cache=True, error_model="numpy", _nrt=False)


class OrcaParams(NamedTuple):
    """ORCA parameters shared by every agent (RVO2's agent defaults)."""

    time_step: float = 0.25
    neighbor_dist: float = 10.0
    max_neighbors: int = 10
    time_horizon: float = 5.0
    time_horizon_obst: float = 5.0


def exact(params: OrcaParams) -> OrcaParams:
    """`params` with each field of its declared type (what the compiled code is built for)."""
    return OrcaParams(
        float(params.time_step),
        float(params.neighbor_dist),
        int(params.max_neighbors),
        float(params.time_horizon),
        float(params.time_horizon_obst),
    )


class ObstacleSet(NamedTuple):
    """RVO2's obstacle edges and obstacle tree for a fixed set of wall segments.

    Edge k starts at `point[k]` and runs along `direction[k]` to `point[next[k]]`; the agent sees
    it from its right side. `node_*` hold RVO2's binary obstacle tree (-1 for none).
    """

    point: np.ndarray  # (K, 2) float32
    direction: np.ndarray  # (K, 2) float32
    next: np.ndarray  # (K,) int64
    prev: np.ndarray  # (K,) int64
    convex: np.ndarray  # (K,) bool
    node_edge: np.ndarray  # (T,) int64
    node_left: np.ndarray  # (T,) int64
    node_right: np.ndarray  # (T,) int64


def _f32_normalize(v: np.ndarray) -> np.ndarray:
    inv = ONE / np.sqrt(F32(v[0] * v[0] + v[1] * v[1]))
    return np.array([v[0] * inv, v[1] * inv], dtype=F32)


def _f32_left_of(a: np.ndarray, b: np.ndarray, c: np.ndarray) -> np.float32:
    """RVO2's leftOf(a, b, c) = det(a - c, b - a), in float32."""
    ac = a - c
    ba = b - a
    return F32(ac[0] * ba[1] - ac[1] * ba[0])


def _f32_det(u: np.ndarray, v: np.ndarray) -> np.float32:
    return F32(u[0] * v[1] - u[1] * v[0])


def build_obstacles(walls: np.ndarray) -> ObstacleSet:
    """Build RVO2's obstacle edges and tree for `walls`, an (M, 2, 2) array of segments.

    Each segment is added as RVO2 adds a two-vertex obstacle (two convex edges, one per side),
    then the obstacle tree is built as `RVOSimulator.processObstacles` builds it, splitting
    edges that cross a splitting line. Results are cached per wall array.
    """
    walls = np.ascontiguousarray(walls, dtype=np.float64)
    if walls.ndim != 3 or walls.shape[1:] != (2, 2):
        raise ValueError(f"walls must have shape (M, 2, 2), got {walls.shape}")
    if not np.all(np.isfinite(walls)):
        raise ValueError("walls contain a non-finite coordinate")
    return _build_obstacles_cached(walls.tobytes(), walls.shape[0])


@lru_cache(maxsize=64)
def _build_obstacles_cached(raw: bytes, m: int) -> ObstacleSet:
    segs = np.frombuffer(raw, dtype=np.float64).reshape(m, 2, 2).astype(F32)
    point: list[np.ndarray] = []
    direction: list[np.ndarray] = []
    nxt: list[int] = []
    prv: list[int] = []
    for a, b in segs:
        if a[0] == b[0] and a[1] == b[1]:
            raise ValueError(f"wall segment {a.tolist()}-{b.tolist()} has zero length")
        k = len(point)
        point += [a.copy(), b.copy()]
        direction += [_f32_normalize(b - a), _f32_normalize(a - b)]
        nxt += [k + 1, k]
        prv += [k + 1, k]
    convex = [True] * len(point)
    node_edge: list[int] = []
    node_left: list[int] = []
    node_right: list[int] = []

    def key(left: int, right: int) -> tuple[int, int]:
        return (max(left, right), min(left, right))

    def build(edges: list[int]) -> int:
        if not edges:
            return -1
        optimal, min_left, min_right = 0, len(edges), len(edges)
        for i, ei in enumerate(edges):
            left_size = right_size = 0
            p1, p2 = point[ei], point[nxt[ei]]
            for j, ej in enumerate(edges):
                if i == j:
                    continue
                j1 = _f32_left_of(p1, p2, point[ej])
                j2 = _f32_left_of(p1, p2, point[nxt[ej]])
                if j1 >= -EPS and j2 >= -EPS:
                    left_size += 1
                elif j1 <= EPS and j2 <= EPS:
                    right_size += 1
                else:
                    left_size += 1
                    right_size += 1
                if key(left_size, right_size) >= key(min_left, min_right):
                    break
            if key(left_size, right_size) < key(min_left, min_right):
                min_left, min_right, optimal = left_size, right_size, i
        ei = edges[optimal]
        p1, p2 = point[ei], point[nxt[ei]]
        left_edges: list[int] = []
        right_edges: list[int] = []
        for j, ej in enumerate(edges):
            if j == optimal:
                continue
            ej2 = nxt[ej]
            j1 = _f32_left_of(p1, p2, point[ej])
            j2 = _f32_left_of(p1, p2, point[ej2])
            if j1 >= -EPS and j2 >= -EPS:
                left_edges.append(ej)
            elif j1 <= EPS and j2 <= EPS:
                right_edges.append(ej)
            else:
                num = _f32_det(p2 - p1, point[ej] - p1)
                t = F32(num / _f32_det(p2 - p1, point[ej] - point[ej2]))
                split = point[ej] + t * (point[ej2] - point[ej])
                new = len(point)
                point.append(split.astype(F32))
                direction.append(direction[ej].copy())
                nxt.append(ej2)
                prv.append(ej)
                convex.append(True)
                nxt[ej] = new
                prv[ej2] = new
                if j1 > 0:
                    left_edges.append(ej)
                    right_edges.append(new)
                else:
                    right_edges.append(ej)
                    left_edges.append(new)
        node = len(node_edge)
        node_edge.append(ei)
        node_left.append(-1)
        node_right.append(-1)
        node_left[node] = build(left_edges)
        node_right[node] = build(right_edges)
        return node

    build(list(range(len(point))))
    i64 = np.int64
    return ObstacleSet(
        point=np.array(point, dtype=F32).reshape(-1, 2),
        direction=np.array(direction, dtype=F32).reshape(-1, 2),
        next=np.array(nxt, dtype=i64),
        prev=np.array(prv, dtype=i64),
        convex=np.array(convex, dtype=np.bool_),
        node_edge=np.array(node_edge, dtype=i64),
        node_left=np.array(node_left, dtype=i64),
        node_right=np.array(node_right, dtype=i64),
    )


# ---------------------------------------------------------------------------------------------
# Compiled kernel. Every scalar is float32 and every expression keeps RVO2's operation order.
# Lines are stored as rows [point.x, point.y, direction.x, direction.y].


@nb.njit(**_KERNEL)
def _det(ax, ay, bx, by):
    return ax * by - ay * bx


@nb.njit(**_KERNEL)
def _lp1(lines, line_no, radius, opt_x, opt_y, direction_opt, result):
    px = lines[line_no, 0]
    py = lines[line_no, 1]
    dx = lines[line_no, 2]
    dy = lines[line_no, 3]
    dot = px * dx + py * dy
    disc = dot * dot + radius * radius - (px * px + py * py)
    if disc < ZERO:
        return False
    sq = np.sqrt(disc)
    t_left = -dot - sq
    t_right = -dot + sq
    for i in range(line_no):
        denominator = _det(dx, dy, lines[i, 2], lines[i, 3])
        numerator = _det(lines[i, 2], lines[i, 3], px - lines[i, 0], py - lines[i, 1])
        if abs(denominator) <= EPS:
            if numerator < ZERO:
                return False
            continue
        t = numerator / denominator
        if denominator >= ZERO:
            t_right = min(t_right, t)
        else:
            t_left = max(t_left, t)
        if t_left > t_right:
            return False
    if direction_opt:
        if opt_x * dx + opt_y * dy > ZERO:
            result[0] = px + t_right * dx
            result[1] = py + t_right * dy
        else:
            result[0] = px + t_left * dx
            result[1] = py + t_left * dy
    else:
        t = dx * (opt_x - px) + dy * (opt_y - py)
        if t < t_left:
            t = t_left
        elif t > t_right:
            t = t_right
        result[0] = px + t * dx
        result[1] = py + t * dy
    return True


@nb.njit(**_KERNEL)
def _lp2(lines, n_lines, radius, opt_x, opt_y, direction_opt, result):
    if direction_opt:
        result[0] = opt_x * radius
        result[1] = opt_y * radius
    elif opt_x * opt_x + opt_y * opt_y > radius * radius:
        inv = ONE / np.sqrt(opt_x * opt_x + opt_y * opt_y)
        result[0] = opt_x * inv * radius
        result[1] = opt_y * inv * radius
    else:
        result[0] = opt_x
        result[1] = opt_y
    for i in range(n_lines):
        if _det(lines[i, 2], lines[i, 3], lines[i, 0] - result[0], lines[i, 1] - result[1]) > ZERO:
            rx = result[0]
            ry = result[1]
            if not _lp1(lines, i, radius, opt_x, opt_y, direction_opt, result):
                result[0] = rx
                result[1] = ry
                return i
    return n_lines


@nb.njit(**_KERNEL)
def _lp3(lines, n_lines, n_obst, begin, radius, result, proj):
    distance = ZERO
    for i in range(begin, n_lines):
        pix = lines[i, 0]
        piy = lines[i, 1]
        dix = lines[i, 2]
        diy = lines[i, 3]
        if _det(dix, diy, pix - result[0], piy - result[1]) > distance:
            for k in range(n_obst):
                for c in range(4):
                    proj[k, c] = lines[k, c]
            n_proj = n_obst
            for j in range(n_obst, i):
                pjx = lines[j, 0]
                pjy = lines[j, 1]
                djx = lines[j, 2]
                djy = lines[j, 3]
                determinant = _det(dix, diy, djx, djy)
                if abs(determinant) <= EPS:
                    if dix * djx + diy * djy > ZERO:
                        continue
                    qx = HALF * (pix + pjx)
                    qy = HALF * (piy + pjy)
                else:
                    s = _det(djx, djy, pix - pjx, piy - pjy) / determinant
                    qx = pix + s * dix
                    qy = piy + s * diy
                ex = djx - dix
                ey = djy - diy
                inv = ONE / np.sqrt(ex * ex + ey * ey)
                proj[n_proj, 0] = qx
                proj[n_proj, 1] = qy
                proj[n_proj, 2] = ex * inv
                proj[n_proj, 3] = ey * inv
                n_proj += 1
            rx = result[0]
            ry = result[1]
            if _lp2(proj, n_proj, radius, -diy, dix, True, result) < n_proj:
                result[0] = rx
                result[1] = ry
            distance = _det(dix, diy, pix - result[0], piy - result[1])


@nb.njit(**_KERNEL)
def _obstacle_neighbors(
    px, py, range_sq, opoint, onext, node_edge, node_left, node_right, nb_dist, nb_edge, stack
):
    """RVO2's queryObstacleTreeRecursive + insertObstacleNeighbor; returns the count."""
    count = 0
    if node_edge.shape[0] == 0:
        return 0
    top = 0
    stack[0, 0] = 0
    stack[0, 1] = 0
    while top >= 0:
        node = stack[top, 0]
        phase = stack[top, 1]
        top -= 1
        e1 = node_edge[node]
        e2 = onext[e1]
        ax = opoint[e1, 0]
        ay = opoint[e1, 1]
        bx = opoint[e2, 0]
        by = opoint[e2, 1]
        left_of = _det(ax - px, ay - py, bx - ax, by - ay)
        if phase == 0:
            # Visit the near side first, then come back to this node.
            top += 1
            stack[top, 0] = node
            stack[top, 1] = 1
            near = node_left[node] if left_of >= ZERO else node_right[node]
            if near >= 0:
                top += 1
                stack[top, 0] = near
                stack[top, 1] = 0
            continue
        sx = bx - ax
        sy = by - ay
        dist_sq_line = left_of * left_of / (sx * sx + sy * sy)
        if dist_sq_line < range_sq:
            if left_of < ZERO:
                r = ((px - ax) * sx + (py - ay) * sy) / (sx * sx + sy * sy)
                if r < ZERO:
                    qx = px - ax
                    qy = py - ay
                elif r > ONE:
                    qx = px - bx
                    qy = py - by
                else:
                    qx = px - (ax + r * sx)
                    qy = py - (ay + r * sy)
                dist_sq = qx * qx + qy * qy
                if dist_sq < range_sq:
                    i = count
                    count += 1
                    while i != 0 and dist_sq < nb_dist[i - 1]:
                        nb_dist[i] = nb_dist[i - 1]
                        nb_edge[i] = nb_edge[i - 1]
                        i -= 1
                    nb_dist[i] = dist_sq
                    nb_edge[i] = e1
            far = node_right[node] if left_of >= ZERO else node_left[node]
            if far >= 0:
                top += 1
                stack[top, 0] = far
                stack[top, 1] = 0
    return count


@nb.njit(**_KERNEL)
def _cutoff_circle_line(vx, vy, cx, cy, rad_th, lines, n):
    """Obstacle line n: the velocity projected on the cut-off circle around (cx, cy)."""
    wx = vx - cx
    wy = vy - cy
    inv = ONE / np.sqrt(wx * wx + wy * wy)
    ux = wx * inv
    uy = wy * inv
    lines[n, 2] = uy
    lines[n, 3] = -ux
    lines[n, 0] = cx + rad_th * ux
    lines[n, 1] = cy + rad_th * uy


@nb.njit(**_KERNEL)
def _cutoff_push(wx, wy, w_len, reach):
    """Agent line on a cut-off circle: its direction and the push u out of the obstacle,
    for w (length w_len) from the circle's centre and the circle's radius `reach`."""
    inv = ONE / w_len
    ux = wx * inv
    uy = wy * inv
    s = reach - w_len
    return uy, -ux, s * ux, s * uy


@nb.njit(**_KERNEL)
def _obstacle_lines(
    px,
    py,
    vx,
    vy,
    radius,
    inv_th_obst,
    n_obst_nb,
    nb_edge,
    opoint,
    odir,
    onext,
    oprev,
    oconvex,
    lines,
):
    """RVO2's obstacle ORCA lines (Agent::computeNewVelocity, first part); returns the count."""
    n = 0
    for k in range(n_obst_nb):
        o1 = nb_edge[k]
        o2 = onext[o1]
        r1x = opoint[o1, 0] - px
        r1y = opoint[o1, 1] - py
        r2x = opoint[o2, 0] - px
        r2y = opoint[o2, 1] - py
        covered = False
        for j in range(n):
            if (
                _det(
                    inv_th_obst * r1x - lines[j, 0],
                    inv_th_obst * r1y - lines[j, 1],
                    lines[j, 2],
                    lines[j, 3],
                )
                - inv_th_obst * radius
                >= -EPS
                and _det(
                    inv_th_obst * r2x - lines[j, 0],
                    inv_th_obst * r2y - lines[j, 1],
                    lines[j, 2],
                    lines[j, 3],
                )
                - inv_th_obst * radius
                >= -EPS
            ):
                covered = True
                break
        if covered:
            continue
        dist_sq1 = r1x * r1x + r1y * r1y
        dist_sq2 = r2x * r2x + r2y * r2y
        radius_sq = radius * radius
        ovx = opoint[o2, 0] - opoint[o1, 0]
        ovy = opoint[o2, 1] - opoint[o1, 1]
        s = (-r1x * ovx + -r1y * ovy) / (ovx * ovx + ovy * ovy)
        qx = -r1x - s * ovx
        qy = -r1y - s * ovy
        dist_sq_line = qx * qx + qy * qy
        if s < ZERO and dist_sq1 <= radius_sq:
            if oconvex[o1]:
                inv = ONE / np.sqrt(r1y * r1y + r1x * r1x)
                lines[n, 0] = ZERO
                lines[n, 1] = ZERO
                lines[n, 2] = -r1y * inv
                lines[n, 3] = r1x * inv
                n += 1
            continue
        if s > ONE and dist_sq2 <= radius_sq:
            if oconvex[o2] and _det(r2x, r2y, odir[o2, 0], odir[o2, 1]) >= ZERO:
                inv = ONE / np.sqrt(r2y * r2y + r2x * r2x)
                lines[n, 0] = ZERO
                lines[n, 1] = ZERO
                lines[n, 2] = -r2y * inv
                lines[n, 3] = r2x * inv
                n += 1
            continue
        if s >= ZERO and s <= ONE and dist_sq_line <= radius_sq:
            lines[n, 0] = ZERO
            lines[n, 1] = ZERO
            lines[n, 2] = -odir[o1, 0]
            lines[n, 3] = -odir[o1, 1]
            n += 1
            continue
        if s < ZERO and dist_sq_line <= radius_sq:
            if not oconvex[o1]:
                continue
            o2 = o1
            leg1 = np.sqrt(dist_sq1 - radius_sq)
            inv = ONE / dist_sq1
            llx = (r1x * leg1 - r1y * radius) * inv
            lly = (r1x * radius + r1y * leg1) * inv
            rlx = (r1x * leg1 + r1y * radius) * inv
            rly = (-r1x * radius + r1y * leg1) * inv
        elif s > ONE and dist_sq_line <= radius_sq:
            if not oconvex[o2]:
                continue
            o1 = o2
            leg2 = np.sqrt(dist_sq2 - radius_sq)
            inv = ONE / dist_sq2
            llx = (r2x * leg2 - r2y * radius) * inv
            lly = (r2x * radius + r2y * leg2) * inv
            rlx = (r2x * leg2 + r2y * radius) * inv
            rly = (-r2x * radius + r2y * leg2) * inv
        else:
            if oconvex[o1]:
                leg1 = np.sqrt(dist_sq1 - radius_sq)
                inv = ONE / dist_sq1
                llx = (r1x * leg1 - r1y * radius) * inv
                lly = (r1x * radius + r1y * leg1) * inv
            else:
                llx = -odir[o1, 0]
                lly = -odir[o1, 1]
            if oconvex[o2]:
                leg2 = np.sqrt(dist_sq2 - radius_sq)
                inv = ONE / dist_sq2
                rlx = (r2x * leg2 + r2y * radius) * inv
                rly = (-r2x * radius + r2y * leg2) * inv
            else:
                rlx = odir[o1, 0]
                rly = odir[o1, 1]
        left_nb = oprev[o1]
        left_foreign = False
        right_foreign = False
        if oconvex[o1] and _det(llx, lly, -odir[left_nb, 0], -odir[left_nb, 1]) >= ZERO:
            llx = -odir[left_nb, 0]
            lly = -odir[left_nb, 1]
            left_foreign = True
        if oconvex[o2] and _det(rlx, rly, odir[o2, 0], odir[o2, 1]) <= ZERO:
            rlx = odir[o2, 0]
            rly = odir[o2, 1]
            right_foreign = True
        lcx = inv_th_obst * (opoint[o1, 0] - px)
        lcy = inv_th_obst * (opoint[o1, 1] - py)
        rcx = inv_th_obst * (opoint[o2, 0] - px)
        rcy = inv_th_obst * (opoint[o2, 1] - py)
        cvx = rcx - lcx
        cvy = rcy - lcy
        same = o1 == o2
        if same:
            t = HALF
        else:
            t = ((vx - lcx) * cvx + (vy - lcy) * cvy) / (cvx * cvx + cvy * cvy)
        t_left = (vx - lcx) * llx + (vy - lcy) * lly
        t_right = (vx - rcx) * rlx + (vy - rcy) * rly
        rad_th = radius * inv_th_obst
        if (t < ZERO and t_left < ZERO) or (same and t_left < ZERO and t_right < ZERO):
            _cutoff_circle_line(vx, vy, lcx, lcy, rad_th, lines, n)
            n += 1
            continue
        if t > ONE and t_right < ZERO:
            _cutoff_circle_line(vx, vy, rcx, rcy, rad_th, lines, n)
            n += 1
            continue
        if t < ZERO or t > ONE or same:
            dist_sq_cutoff = INF32
        else:
            qx = vx - (lcx + t * cvx)
            qy = vy - (lcy + t * cvy)
            dist_sq_cutoff = qx * qx + qy * qy
        if t_left < ZERO:
            dist_sq_left = INF32
        else:
            qx = vx - (lcx + t_left * llx)
            qy = vy - (lcy + t_left * lly)
            dist_sq_left = qx * qx + qy * qy
        if t_right < ZERO:
            dist_sq_right = INF32
        else:
            qx = vx - (rcx + t_right * rlx)
            qy = vy - (rcy + t_right * rly)
            dist_sq_right = qx * qx + qy * qy
        if dist_sq_cutoff <= dist_sq_left and dist_sq_cutoff <= dist_sq_right:
            dx = -odir[o1, 0]
            dy = -odir[o1, 1]
            cx = lcx
            cy = lcy
        elif dist_sq_left <= dist_sq_right:
            if left_foreign:
                continue
            dx = llx
            dy = lly
            cx = lcx
            cy = lcy
        else:
            if right_foreign:
                continue
            dx = -rlx
            dy = -rly
            cx = rcx
            cy = rcy
        lines[n, 2] = dx
        lines[n, 3] = dy
        lines[n, 0] = cx + rad_th * -dy
        lines[n, 1] = cy + rad_th * dx
        n += 1
    return n


@nb.njit(**_KERNEL)
def solve_scene(
    pos,
    vel,
    pref,
    radii,
    max_speeds,
    mask,
    out,
    params,
    yielding,
    yield_horizon_obst,
    obst,
    fbuf,
    ibuf,
):
    """New velocities `out` (N, 2) of one scene's present agents under `params` (an
    OrcaParams) among the walls `obst` (an ObstacleSet); buffers from `workspace`. Agents
    where `yielding` is True look `yield_horizon_obst` ahead for walls instead of
    `params.time_horizon_obst` (RVO2's per-agent timeHorizonObst).

    Callable from other compiled code: the world dynamics solve their crowds with it.
    """
    time_step, neighbor_dist, max_neighbors, time_horizon, time_horizon_obst = params
    opoint, odir, onext, oprev, oconvex, node_edge, node_left, node_right = obst
    n_agents = mask.shape[0]
    n_edges = opoint.shape[0]
    max_lines = n_edges + max_neighbors
    lines = fbuf[: 4 * max_lines].reshape((max_lines, 4))
    proj = fbuf[4 * max_lines : 8 * max_lines].reshape((max_lines, 4))
    at = 8 * max_lines
    result = fbuf[at : at + 2]
    obst_dist = fbuf[at + 2 : at + 2 + n_edges]
    agent_dist = fbuf[at + 2 + n_edges : at + 2 + n_edges + max_neighbors]
    at += 2 + n_edges + max_neighbors
    px_ = fbuf[at : at + n_agents]
    py_ = fbuf[at + n_agents : at + 2 * n_agents]
    vx_ = fbuf[at + 2 * n_agents : at + 3 * n_agents]
    vy_ = fbuf[at + 3 * n_agents : at + 4 * n_agents]
    r_ = fbuf[at + 4 * n_agents : at + 5 * n_agents]
    obst_edge = ibuf[:n_edges]
    agent_idx = ibuf[n_edges : n_edges + max_neighbors]
    n_nodes = node_edge.shape[0]
    stack = ibuf[n_edges + max_neighbors : n_edges + max_neighbors + 4 * n_nodes + 4].reshape(
        (2 * n_nodes + 2, 2)
    )
    f_step = np.float32(time_step)
    inv_th = ONE / np.float32(time_horizon)
    th_obst = np.float32(time_horizon_obst)
    inv_step = ONE / f_step
    nd = np.float32(neighbor_dist)
    neighbor_range_sq = nd * nd
    for i in range(n_agents):
        px_[i] = np.float32(pos[i, 0])
        py_[i] = np.float32(pos[i, 1])
        vx_[i] = np.float32(vel[i, 0])
        vy_[i] = np.float32(vel[i, 1])
        r_[i] = np.float32(radii[i])
    for i in range(n_agents):
        if not mask[i]:
            out[i, 0] = ZERO
            out[i, 1] = ZERO
            continue
        px = px_[i]
        py = py_[i]
        vx = vx_[i]
        vy = vy_[i]
        radius = r_[i]
        max_speed = np.float32(max_speeds[i])
        th_i = np.float32(yield_horizon_obst) if yielding[i] else th_obst
        # Obstacle neighbours.
        rng = th_i * max_speed + radius
        n_obst_nb = _obstacle_neighbors(
            px,
            py,
            rng * rng,
            opoint,
            onext,
            node_edge,
            node_left,
            node_right,
            obst_dist,
            obst_edge,
            stack,
        )
        # Agent neighbours: RVO2's insertAgentNeighbor over agents in index order.
        n_nb = 0
        if max_neighbors > 0:
            range_sq = neighbor_range_sq
            for j in range(n_agents):
                if j == i or not mask[j]:
                    continue
                qx = px - px_[j]
                qy = py - py_[j]
                dist_sq = qx * qx + qy * qy
                if dist_sq < range_sq:
                    if n_nb < max_neighbors:
                        n_nb += 1
                    k = n_nb - 1
                    while k != 0 and dist_sq < agent_dist[k - 1]:
                        agent_dist[k] = agent_dist[k - 1]
                        agent_idx[k] = agent_idx[k - 1]
                        k -= 1
                    agent_dist[k] = dist_sq
                    agent_idx[k] = j
                    if n_nb == max_neighbors:
                        range_sq = agent_dist[n_nb - 1]
        n = _obstacle_lines(
            px,
            py,
            vx,
            vy,
            radius,
            ONE / th_i,
            n_obst_nb,
            obst_edge,
            opoint,
            odir,
            onext,
            oprev,
            oconvex,
            lines,
        )
        n_obst = n
        for k in range(n_nb):
            j = agent_idx[k]
            rpx = px_[j] - px
            rpy = py_[j] - py
            rvx = vx - vx_[j]
            rvy = vy - vy_[j]
            dist_sq = rpx * rpx + rpy * rpy
            comb = radius + r_[j]
            comb_sq = comb * comb
            if dist_sq > comb_sq:
                wx = rvx - inv_th * rpx
                wy = rvy - inv_th * rpy
                w_len_sq = wx * wx + wy * wy
                dot = wx * rpx + wy * rpy
                if dot < ZERO and dot * dot > comb_sq * w_len_sq:
                    dx, dy, ux, uy = _cutoff_push(wx, wy, np.sqrt(w_len_sq), comb * inv_th)
                else:
                    leg = np.sqrt(dist_sq - comb_sq)
                    inv = ONE / dist_sq
                    if _det(rpx, rpy, wx, wy) > ZERO:
                        dx = (rpx * leg - rpy * comb) * inv
                        dy = (rpx * comb + rpy * leg) * inv
                    else:
                        dx = -((rpx * leg + rpy * comb) * inv)
                        dy = -((-rpx * comb + rpy * leg) * inv)
                    d = rvx * dx + rvy * dy
                    ux = d * dx - rvx
                    uy = d * dy - rvy
            else:
                wx = rvx - inv_step * rpx
                wy = rvy - inv_step * rpy
                dx, dy, ux, uy = _cutoff_push(wx, wy, np.sqrt(wx * wx + wy * wy), comb * inv_step)
            lines[n, 0] = vx + HALF * ux
            lines[n, 1] = vy + HALF * uy
            lines[n, 2] = dx
            lines[n, 3] = dy
            n += 1
        opt_x = np.float32(pref[i, 0])
        opt_y = np.float32(pref[i, 1])
        fail = _lp2(lines, n, max_speed, opt_x, opt_y, False, result)
        if fail < n:
            _lp3(lines, n, n_obst, fail, max_speed, result, proj)
        out[i, 0] = result[0]
        out[i, 1] = result[1]


@nb.njit(**_KERNEL)
def _solve_scenes(pos, vel, pref, radii, max_speeds, mask, params, obst, out, fbuf, ibuf):
    for b in range(mask.shape[0]):
        solve_scene(
            pos[b],
            vel[b],
            pref[b],
            radii[b],
            max_speeds[b],
            mask[b],
            out[b],
            params,
            mask[b],  # nobody yields here: every agent's wall horizon is time_horizon_obst
            params.time_horizon_obst,
            obst,
            fbuf,
            ibuf,
        )


@nb.njit(cache=True)
def workspace(n_agents: int, obst: ObstacleSet, max_neighbors: int) -> tuple[np.ndarray, ...]:
    """Scratch buffers (float32, int64) for `_solve_scenes` with these sizes."""
    n_edges = obst.point.shape[0]
    max_lines = n_edges + max_neighbors
    fbuf = np.empty(8 * max_lines + 2 + n_edges + max_neighbors + 5 * n_agents, dtype=np.float32)
    ibuf = np.empty(n_edges + max_neighbors + 4 * obst.node_edge.shape[0] + 4, dtype=np.int64)
    return fbuf, ibuf


def compute_velocities(
    positions: np.ndarray,
    velocities: np.ndarray,
    pref_velocities: np.ndarray,
    radii: np.ndarray,
    max_speeds: np.ndarray,
    mask: np.ndarray | None,
    walls: np.ndarray | ObstacleSet | None,
    params: OrcaParams | None = None,
) -> np.ndarray:
    """New velocities (B, N, 2) float32 that RVO2 gives B scenes of N agents in one step.

    `positions`, `velocities`, `pref_velocities` are (B, N, 2); `radii`, `max_speeds` and `mask`
    (B, N), `mask` None meaning every agent is present. `walls` is an (M, 2, 2) array of
    segments (or a prebuilt `ObstacleSet`) shared by all scenes. Inputs are rounded to float32
    as pyrvo rounds them.
    """
    params = OrcaParams() if params is None else params
    positions = np.asarray(positions)
    if positions.ndim != 3 or positions.shape[2] != 2:
        raise ValueError(f"positions must have shape (B, N, 2), got {positions.shape}")
    shape = positions.shape[:2]
    velocities = np.asarray(velocities)
    pref_velocities = np.asarray(pref_velocities)
    for name, arr in (("velocities", velocities), ("pref_velocities", pref_velocities)):
        if arr.shape != positions.shape:
            raise ValueError(f"{name} must have shape {positions.shape}, got {arr.shape}")
    radii = np.broadcast_to(np.asarray(radii, dtype=np.float64), shape)
    max_speeds = np.broadcast_to(np.asarray(max_speeds, dtype=np.float64), shape)
    mask = np.ones(shape, dtype=np.bool_) if mask is None else np.asarray(mask, dtype=np.bool_)
    if mask.shape != shape:
        raise ValueError(f"mask must have shape {shape}, got {mask.shape}")
    if params.max_neighbors < 0 or params.time_step <= 0:
        raise ValueError(f"invalid ORCA parameters {params}")
    if params.time_horizon <= 0 or params.time_horizon_obst <= 0:
        raise ValueError(f"ORCA time horizons must be positive, got {params}")
    obst = (
        walls
        if isinstance(walls, ObstacleSet)
        else build_obstacles(np.zeros((0, 2, 2)) if walls is None else walls)
    )
    out = np.empty(positions.shape, dtype=np.float32)
    fbuf, ibuf = workspace(shape[1], obst, int(params.max_neighbors))
    _solve_scenes(
        positions,
        velocities,
        pref_velocities,
        radii,
        max_speeds,
        mask,
        exact(params),
        obst,
        out,
        fbuf,
        ibuf,
    )
    return out
