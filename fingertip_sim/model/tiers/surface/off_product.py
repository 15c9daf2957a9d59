"""The Gauss-Seidel solve's running product A_off v, kept up to date as the iterate changes."""

from __future__ import annotations

from numba import njit

from fingertip_sim.model.state import FloatArray
from fingertip_sim.model.tiers.surface.layout import WIDTH, NodeIndex


@njit(cache=True, nogil=True)
def off_product(ncol: NodeIndex, a_off: FloatArray, v: FloatArray, offv: FloatArray) -> None:
    """``offv`` = A_off v over the first n = len(v) nodes (``a_off``: A's off-diagonal blocks in the fixed-width
    rows of ``ncol``, padded with zero blocks on the row itself)."""
    n = v.shape[0]
    vf = v.reshape(2 * n)
    oaf = a_off.reshape(a_off.shape[0] * WIDTH * 4)
    for i in range(n):
        sx = 0.0
        sy = 0.0
        row = 4 * WIDTH * i
        for j in range(WIDTH):
            c = ncol[i, j]
            if c == i:
                break  # the padding
            ux = vf[2 * c]
            uy = vf[2 * c + 1]
            o = row + 4 * j
            sx += oaf[o] * ux + oaf[o + 1] * uy
            sy += oaf[o + 2] * ux + oaf[o + 3] * uy
        offv[i, 0] = sx
        offv[i, 1] = sy


@njit(cache=True, nogil=True, inline="always")
def scatter_change(i: int, dx: float, dy: float, ncol: NodeIndex, oaf: FloatArray, offf: FloatArray) -> None:
    """Node i's velocity changed by (dx, dy), in a sweep or outside one: add A_ci (dx, dy) = A_ic^T (dx, dy) to
    each neighbour c's entries of the flat ``offf`` (A_off v; ``oaf`` the flat off-diagonal blocks)."""
    row = 4 * WIDTH * i
    for j in range(WIDTH):
        c = ncol[i, j]
        if c == i:
            break  # the padding
        o = row + 4 * j
        offf[2 * c] += oaf[o] * dx + oaf[o + 2] * dy
        offf[2 * c + 1] += oaf[o + 1] * dx + oaf[o + 3] * dy
