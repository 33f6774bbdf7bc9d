"""Road links from the centre lines of a road mask (priors with a road surface but no network).

Steps of :func:`centreline_links_from_mask`:

1. **Skeleton.** Holes smaller than a disc of the median road width are filled
   (:func:`fill_small_holes`: islands and labelling gaps, not blocks or roundabout centres); then
   Zhang-Suen thinning (:func:`zhang_suen_thinning`) reduces the mask to a skeleton
   one or two cells thick (a diagonal comes out as a staircase).
2. **Graph.** Skeleton cells are nodes, joined to their 8 neighbours; a diagonal edge is dropped
   where the two cells also share a 4-neighbour on the skeleton (the staircase's corner), so a
   staircase is a simple path and not a chain of triangles (:func:`skeleton_graph`).
3. **Junctions** are the cells with three or more neighbours in that graph, i.e. three or more
   branches; a cell of a diagonal staircase has two. Touching junction cells form one junction.
4. **Branches.** The other cells fall into chains (connected components); each chain is walked
   from one end to the other, and its ends are attached to the junctions they touch. A chain
   with no end at all is a closed loop (a ring road, a roundabout without arms). Where a road
   leaves the grid, the border cuts it and thinning bends the skeleton into the cut's corner, so
   a free end is trimmed back to the first cell whose inscribed disc does not reach the border.
5. **Pruning.** A branch with a free end that is shorter than the road width at its junction is
   a spur of the skeleton (thinning grows one from a corner or a bump of the road edge), not a
   road: it is dropped. A junction left with two branches joins them into one. Short branches
   between two junctions are kept: an oblique crossing thins into two 3-way junctions and a
   short link between them, and a plaza with side streets every few metres (the SDD scene) is
   a chain of such links, whose direction is the plaza's.
6. **Links.** Every remaining branch is one link with control points every ``control_spacing`` m
   and the nominal width ``2 * median(boundary distance) + res / 2`` along it (skeleton cells sit
   on cell centres, up to half a cell off the true centre line; the half cell removes the bias
   between odd and even widths). A closed loop's control points start and end at one point.

Frames: the mask is on ``geometry`` (``map``), links are in ``map``, metres.
"""
from __future__ import annotations

import dataclasses
import math

import numpy as np
import scipy.ndimage as ndi
import scipy.sparse as sp
from scipy.sparse import csgraph

from pedsem_ros.core.grid import GridGeometry
from pedsem_ros.semantics.road_prior import (
    EmptyRoadMaskError,
    GeometryMismatchError,
    RoadLink,
    RoadPriorError,
    unsigned_boundary_distance,
)

__all__ = ['zhang_suen_thinning', 'skeleton_graph', 'median_width', 'fill_small_holes', 'centreline_links_from_mask']


def zhang_suen_thinning(mask: np.ndarray, max_iterations: int = 10_000) -> np.ndarray:
    """Skeleton of a bool mask (Zhang & Suen, CACM 1984), vectorised per sub-pass.

    Works on the mask's bounding box only, in uint8 (neighbour counts are at most 8).
    """
    mask = np.asarray(mask, dtype=bool)
    out = np.zeros(mask.shape, dtype=bool)
    rows, cols = np.nonzero(mask)
    if rows.size == 0:
        return out
    r0, r1, c0, c1 = rows.min(), rows.max() + 1, cols.min(), cols.max() + 1
    image = np.pad(mask[r0:r1, c0:c1], 1).astype(np.uint8)
    for _ in range(max_iterations):
        changed = False
        for sub_pass in (0, 1):
            p = image
            # Neighbours P2..P9 clockwise from north (row - 1 is "north" in array order).
            p2 = p[:-2, 1:-1]; p3 = p[:-2, 2:]; p4 = p[1:-1, 2:]; p5 = p[2:, 2:]
            p6 = p[2:, 1:-1]; p7 = p[2:, :-2]; p8 = p[1:-1, :-2]; p9 = p[:-2, :-2]
            ring = [p2, p3, p4, p5, p6, p7, p8, p9, p2]
            neighbours = p2 + p3 + p4 + p5 + p6 + p7 + p8 + p9
            transitions = np.zeros_like(neighbours)
            for k in range(8):
                transitions += ring[k + 1] > ring[k]   # a 0 -> 1 step round the ring
            if sub_pass == 0:
                cond = (p2 * p4 * p6 == 0) & (p4 * p6 * p8 == 0)
            else:
                cond = (p2 * p4 * p8 == 0) & (p2 * p6 * p8 == 0)
            remove = ((p[1:-1, 1:-1] == 1) & (neighbours >= 2) & (neighbours <= 6)
                      & (transitions == 1) & cond)
            if remove.any():
                image[1:-1, 1:-1][remove] = 0
                changed = True
        if not changed:
            break
    out[r0:r1, c0:c1] = image[1:-1, 1:-1].astype(bool)
    return out


_FOUR = [(-1, 0), (0, -1), (0, 1), (1, 0)]
_DIAGONAL = [(-1, -1), (-1, 1), (1, -1), (1, 1)]


def skeleton_graph(skeleton: np.ndarray) -> tuple[np.ndarray, sp.csr_array]:
    """Skeleton cells (flat indices) and their adjacency, staircase diagonals left out.

    Cells are joined to their 4-neighbours, and to a diagonal neighbour only when neither of the
    two cells between them is on the skeleton (otherwise that cell already joins them).
    """
    skeleton = np.asarray(skeleton, dtype=bool)
    height, width = skeleton.shape
    padded = np.pad(skeleton, 1)
    cells = np.flatnonzero(skeleton)
    lookup = np.full(skeleton.size, -1, dtype=np.int64)
    lookup[cells] = np.arange(cells.size)
    rows, cols = np.divmod(cells, width)
    src, dst = [], []
    for dr, dc in _FOUR + _DIAGONAL:
        r, c = rows + dr, cols + dc
        ok = padded[r + 1, c + 1]
        if dr and dc:
            ok &= ~padded[r + 1, cols + 1] & ~padded[rows + 1, c + 1]
        src.append(np.flatnonzero(ok))
        dst.append(lookup[r[ok] * width + c[ok]])
    src_all, dst_all = np.concatenate(src), np.concatenate(dst)
    adjacency = sp.csr_array((np.ones(src_all.size, dtype=np.int8), (src_all, dst_all)),
                             shape=(cells.size, cells.size))
    return cells, adjacency


@dataclasses.dataclass
class _Branch:
    """A skeleton path between two graph nodes (junction ids, or free-end ids)."""

    start: int
    end: int
    cells: list[int]   # indices into the skeleton cell list, in order from start to end
    xy: np.ndarray | None = None  # (n, 2) m, with the junction points at the ends

    def path(self) -> np.ndarray:
        """The branch's ``(n, 2)`` points (m), once they are set."""
        if self.xy is None:
            raise ValueError('branch points are not set yet')
        return self.xy

    def other(self, node: int) -> int:
        return self.end if node == self.start else self.start


def _walk(members: np.ndarray, adjacency: sp.csr_array) -> tuple[list[int], bool]:
    """Order the cells of a chain (max degree 2) from one end; ``closed`` if it has no end."""
    member_set = set(members.tolist())
    neighbours = {int(m): [int(n) for n in adjacency.indices[adjacency.indptr[m]:adjacency.indptr[m + 1]]
                           if int(n) in member_set] for m in members}
    ends = [m for m, near in neighbours.items() if len(near) <= 1]
    closed = not ends
    start = ends[0] if ends else int(members[0])
    path, seen = [start], {start}
    while True:
        step = [n for n in neighbours[path[-1]] if n not in seen]
        if not step:
            break
        path.append(step[0])
        seen.add(step[0])
    return path, closed


def _branches(adjacency: sp.csr_array, junction_label: np.ndarray,
              n_junctions: int) -> tuple[list[_Branch], list[list[int]]]:
    """Split the skeleton at its junctions into branches; also the closed loops (cell lists)."""
    chain_nodes = np.flatnonzero(junction_label < 0)
    if chain_nodes.size == 0:
        return [], []
    n_chains, chain_label = csgraph.connected_components(adjacency[chain_nodes][:, chain_nodes], directed=False)
    order = np.argsort(chain_label, kind='stable')
    bounds = np.r_[0, np.cumsum(np.bincount(chain_label, minlength=n_chains))]

    def touching(cell: int) -> list[int]:
        near = adjacency.indices[adjacency.indptr[cell]:adjacency.indptr[cell + 1]]
        return sorted({int(junction_label[n]) for n in near if junction_label[n] >= 0})

    branches: list[_Branch] = []
    loops: list[list[int]] = []
    next_free = n_junctions
    for chain in range(n_chains):
        path, closed = _walk(chain_nodes[order[bounds[chain]:bounds[chain + 1]]], adjacency)
        head, tail = touching(path[0]), touching(path[-1])
        if closed and not head:
            loops.append(path)
            continue
        if len(path) == 1:
            start = head[0] if head else -1
            end = head[1] if len(head) >= 2 else -1
        else:
            start = head[0] if head else -1
            end = tail[-1] if tail else -1
        if start < 0:
            start, next_free = next_free, next_free + 1
        if end < 0:
            end, next_free = next_free, next_free + 1
        branches.append(_Branch(start, end, path))
    return branches, loops


def _length(xy: np.ndarray) -> float:
    return float(np.sum(np.hypot(*np.diff(xy, axis=0).T))) if len(xy) > 1 else 0.0


def median_width(road: np.ndarray, resolution: float, skeleton: np.ndarray | None = None,
                 boundary: np.ndarray | None = None) -> float:
    """Median road width of a mask, m: twice the median boundary distance on its skeleton, plus
    half a cell (skeleton cells sit on cell centres). ``skeleton`` / ``boundary`` save recomputing."""
    skeleton = zhang_suen_thinning(road) if skeleton is None else skeleton
    boundary = unsigned_boundary_distance(road, resolution) if boundary is None else boundary
    if not skeleton.any():
        return resolution
    return 2.0 * float(np.median(boundary[skeleton])) + 0.5 * resolution


def fill_small_holes(road: np.ndarray, resolution: float, max_area: float | None = None) -> np.ndarray:
    """The mask with its holes (non-road regions not touching the grid border) smaller than
    ``max_area`` m^2 filled.

    ``None``: a disc as wide as the mask's :func:`median_width`. A hole that small is a traffic
    island, a lamp post or a labelling gap, not a block or a roundabout's centre, and thinning
    would ring it with a loop of links.
    """
    road = np.asarray(road, dtype=bool)
    labels, count = ndi.label(~road)
    if count == 0:
        return road
    if max_area is None:
        max_area = math.pi * (0.5 * median_width(road, resolution)) ** 2
    on_border = np.unique(np.r_[labels[0], labels[-1], labels[:, 0], labels[:, -1]])
    small = np.bincount(labels.ravel(), minlength=count + 1) * resolution ** 2 < max_area
    small[0] = False
    small[on_border] = False
    return np.asarray(road | small[labels])


@dataclasses.dataclass
class _Skeleton:
    """The skeleton graph with its cells' positions (m) and boundary distances (m), and junctions."""

    adjacency: sp.csr_array
    xy: np.ndarray              # (n, 2)
    boundary: np.ndarray        # (n,)
    border: np.ndarray          # (n,) bool: the cell's inscribed disc reaches the grid border
    junction_label: np.ndarray  # (n,) junction id, -1 on chains
    members: dict[int, list[int]]   # junction id -> its cells
    resolution: float

    @property
    def n_junctions(self) -> int:
        return len(self.members)

    def width_at(self, node: int) -> float:
        """Road width at a junction, m: twice the largest boundary distance of its cells, plus a cell."""
        return float(2.0 * np.max(self.boundary[self.members[node]]) + self.resolution)

    def centre(self, node: int) -> np.ndarray:
        return np.asarray(self.xy[self.members[node]].mean(axis=0))

    def path_xy(self, branch: _Branch) -> np.ndarray:
        """The branch's cells, from its start junction's centre to its end junction's."""
        head = [self.centre(branch.start)] if branch.start < self.n_junctions else []
        tail = [self.centre(branch.end)] if branch.end < self.n_junctions else []
        return np.array(head + list(self.xy[branch.cells]) + tail)


def _skeleton(road: np.ndarray, geometry: GridGeometry, max_hole_area: float | None) -> _Skeleton:
    res = geometry.resolution
    skeleton = zhang_suen_thinning(road)
    boundary = unsigned_boundary_distance(road, res)
    if max_hole_area is None:
        max_hole_area = math.pi * (0.5 * median_width(road, res, skeleton, boundary)) ** 2
    filled = fill_small_holes(road, res, max_hole_area)
    if np.count_nonzero(filled) != np.count_nonzero(road):
        road, skeleton = filled, zhang_suen_thinning(filled)
        boundary = unsigned_boundary_distance(road, res)
    cells, adjacency = skeleton_graph(skeleton)
    if cells.size < 2:
        raise RoadPriorError('the road mask is too thin or small to have a centre line')
    rows, cols = np.divmod(cells, geometry.width)
    cell_boundary = boundary[rows, cols]
    border = np.minimum.reduce([rows, cols, geometry.height - 1 - rows, geometry.width - 1 - cols]) * res + 0.5 * res
    junction_cells = np.flatnonzero(np.diff(adjacency.indptr) >= 3)
    junction_label = np.full(cells.size, -1, dtype=np.int64)
    members: dict[int, list[int]] = {}
    if junction_cells.size:
        _, labels = csgraph.connected_components(adjacency[junction_cells][:, junction_cells], directed=False)
        junction_label[junction_cells] = labels
        for cell, label in zip(junction_cells.tolist(), labels.tolist()):
            members.setdefault(label, []).append(cell)
    return _Skeleton(adjacency, np.column_stack(geometry.cell_to_world(rows, cols)), cell_boundary,
                     border <= cell_boundary + res, junction_label, members, res)


def _ends_at(branches: list[_Branch]) -> dict[int, list[_Branch]]:
    """Node -> the branches ending there (a loop branch twice)."""
    ends: dict[int, list[_Branch]] = {}
    for branch in branches:
        ends.setdefault(branch.start, []).append(branch)
        ends.setdefault(branch.end, []).append(branch)
    return ends


def _drop_spurs(graph: _Skeleton, branches: list[_Branch], min_branch_length: float | None) -> list[_Branch]:
    """(5) Free-ended branches shorter than the road width at their junction (or
    ``min_branch_length``), and loops at one junction shorter than pi times its width (round a
    hole narrower than the road, not a ring road)."""
    ends = _ends_at(branches)
    n = graph.n_junctions

    def is_spur(branch: _Branch) -> bool:
        fixed = [node for node in (branch.start, branch.end) if node < n]
        length = _length(graph.path_xy(branch))
        if len(fixed) == 1:
            limit = graph.width_at(fixed[0]) if min_branch_length is None else min_branch_length
            return length < limit and len(ends[fixed[0]]) >= 3
        if len(fixed) == 2 and fixed[0] == fixed[1]:
            return length < math.pi * graph.width_at(fixed[0])
        return False
    return [branch for branch in branches if not is_spur(branch)]


def _trim_at_border(graph: _Skeleton, branches: list[_Branch]) -> None:
    """(5) Free ends whose inscribed disc reaches the grid border are trimmed back (in place).

    The border cuts a road that leaves the grid, and thinning bends the skeleton into the cut's
    corner. Done after the spur test, which must see the whole branch.
    """
    n = graph.n_junctions
    for branch in branches:
        cells = branch.cells
        if branch.end >= n:
            while len(cells) > 2 and graph.border[cells[-1]]:
                cells = cells[:-1]
        if branch.start >= n:
            while len(cells) > 2 and graph.border[cells[0]]:
                cells = cells[1:]
        branch.cells = cells


def _join_through(graph: _Skeleton, branches: list[_Branch]) -> list[_Branch]:
    """(5) A junction left with exactly two branch ends joins the two branches into one."""
    for branch in branches:
        branch.xy = graph.path_xy(branch)
    ends = _ends_at(branches)
    alive = {id(branch): branch for branch in branches}
    for node in range(graph.n_junctions):
        around = [branch for branch in ends.get(node, []) if id(branch) in alive]
        if len(around) != 2 or around[0] is around[1]:
            continue
        first, second = around
        if first.end != node:
            first = _Branch(first.end, first.start, first.cells[::-1], first.path()[::-1])
        if second.start != node:
            second = _Branch(second.end, second.start, second.cells[::-1], second.path()[::-1])
        joined = _Branch(first.start, second.end, first.cells + second.cells, np.vstack([first.path(), second.path()[1:]]))
        del alive[id(around[0])], alive[id(around[1])]
        alive[id(joined)] = joined
        for far_node in (joined.start, joined.end):   # the joined branch now ends where they did
            ends[far_node] = [joined if b is around[0] or b is around[1] else b for b in ends.get(far_node, [])]
    return list(alive.values())


def centreline_links_from_mask(road: np.ndarray, geometry: GridGeometry, min_branch_length: float | None = None,
                               control_spacing: float = 3.0, min_link_length: float | None = None,
                               prefix: str = 'skeleton', max_hole_area: float | None = None) -> list[RoadLink]:
    """Road links along the centre lines of a road mask (module docstring: the steps).

    Args:
        road: bool ``(height, width)`` road surface on ``geometry``.
        geometry: the map geometry (``map``).
        min_branch_length: a free-ended branch shorter than this (m) is a spur and is dropped;
            ``None``: the road width at its junction (twice the boundary distance there), the
            longest spur thinning grows from an edge of a road that wide.
        control_spacing: distance between control points along a link, m.
        min_link_length: an isolated piece (free at both ends) shorter than this (m) is dropped;
            ``None``: its own width (a blob, not a road).
        prefix: link ids are ``{prefix}_{n}``.
        max_hole_area: holes in the mask smaller than this (m^2) are filled first
            (:func:`fill_small_holes`; ``None``: a disc of the median road width).

    Raises :class:`RoadPriorError` if no link is left.
    """
    road = np.asarray(road, dtype=bool)
    if road.shape != geometry.shape:
        raise GeometryMismatchError(f'road mask has shape {road.shape}, the map is {geometry.shape}')
    if not road.any():
        raise EmptyRoadMaskError('the road mask is empty')
    if not control_spacing > 0.0:
        raise RoadPriorError(f'control_spacing must be positive, got {control_spacing!r}')
    res = geometry.resolution
    graph = _skeleton(road, geometry, max_hole_area)
    branches, loops = _branches(graph.adjacency, graph.junction_label, graph.n_junctions)
    branches = _drop_spurs(graph, branches, min_branch_length)
    _trim_at_border(graph, branches)
    branches = _join_through(graph, branches)

    n = graph.n_junctions
    pieces = [(b.cells, b.path(), b.start >= n and b.end >= n) for b in branches]
    pieces += [(loop, graph.xy[loop + [loop[0]]], True) for loop in loops]
    links: list[RoadLink] = []
    for path_cells, xy, alone in pieces:
        arc = np.r_[0.0, np.cumsum(np.hypot(*np.diff(xy, axis=0).T))]
        width = max(float(2.0 * np.median(graph.boundary[path_cells]) + 0.5 * res), res)
        limit = width if min_link_length is None else min_link_length
        if arc[-1] < res or (alone and arc[-1] < limit):
            continue
        marks = np.arange(0.0, arc[-1], control_spacing)
        keep = np.unique(np.r_[np.searchsorted(arc, marks), len(xy) - 1])
        if len(keep) < 3 <= len(xy):  # at least three control points where the path has them
            keep = np.unique(np.r_[0, len(xy) // 2, len(xy) - 1])
        links.append(RoadLink(f'{prefix}_{len(links)}', width, xy[keep]))
    if not links:
        raise RoadPriorError('no centre-line link survived pruning; lower min_branch_length / min_link_length')
    return links
