"""Reductions over the edges of a kNN graph that never hold all the edges at once.

EdgeConv (Wang et al. 2019, Eq. 7-8 with the asymmetric edge function of Eq. 8,
h(x_i, x_j) = MLP(cat(x_j - x_i, x_i)), aggregated by a max over the k neighbours j of i)
has a first Linear that splits per point (see `methods.learning.dgcnn.EdgeConv`): its value on
edge (i, j) is u_ij = A[nbr_ij] + B_i with A, B of shape (N, C). What follows it (BatchNorm
with the statistics of all N k edges, LeakyReLU, the second Linear of a two-layer edge MLP,
the max over j) is reduced here either in closed form from per-point sums or block by block
of `block_rows` points: an (rows, k, C) tensor exists only inside one block, and nothing per
edge is kept for the backward pass (the blocks are recomputed there). What is kept is O(N C):
the inputs, and per output channel the neighbour that gave the max.

Functions (nbr (N, k) int64 rows into A):
- `neighbour_sum(A, nbr)` -> S (N, C), S_i = sum_j A[nbr_ij], differentiable;
- `edge_moments(A, B, nbr)` -> float64 (sum_ij u_ij, sum_ij u_ij^2), (C,) each, differentiable;
- `first_argmax(z)` -> `z.max(1)` of an (r, k, C) block, faster;
- `edge_extreme(A, nbr, sign)` -> (N, C) row of A attaining max_j sign_c A[nbr_ij, c] (an index);
- `edge_mlp_extreme(P, Q, nbr, slope, W, sign, stats)` -> for z_ij = W LeakyReLU(P[nbr_ij] + Q_i)
  the per-channel extreme z_{i j*} with j* = argmax_j sign_c z_ijc (N, C_out), and the float64
  sums of z and z^2 over all edges (C_out,), differentiable in P, Q and W.
"""
from __future__ import annotations

import warnings

import torch
from torch.nn import functional

# Edges (rows x k) x channels per block: 256 KiB of float32, which stays in cache.
BLOCK_ELEMENTS = 1 << 16


def block_rows(n: int, k: int, c: int) -> int:
    """Points per block for (rows, k, c) edge tensors of about BLOCK_ELEMENTS elements."""
    return max(1, min(n, BLOCK_ELEMENTS // max(1, k * c)))


def _blocks(n: int, rows: int):
    for s in range(0, n, rows):
        yield s, min(n, s + rows)


def _gather(a: torch.Tensor, nbr: torch.Tensor) -> torch.Tensor:
    """a (N, C), nbr (r, k) -> (r, k, C) rows a[nbr]."""
    return a.index_select(0, nbr.reshape(-1)).view(*nbr.shape, a.shape[1])


class NeighbourSum(torch.autograd.Function):
    """S_i = sum_j A[nbr_ij]: A (N, C), nbr (N, k) -> (N, C), i.e. M A with the (N, N)
    adjacency M (M_ip = number of j with nbr_ij = p); the backward is M^T G, k index_adds."""

    @staticmethod
    def forward(ctx, a, nbr):
        n, k = nbr.shape
        with warnings.catch_warnings():  # "sparse CSR support is in beta"
            warnings.simplefilter("ignore", UserWarning)
            adjacency = torch.sparse_csr_tensor(torch.arange(0, n * k + 1, k), nbr.reshape(-1),
                                                torch.ones(n * k, dtype=a.dtype), (n, a.shape[0]),
                                                check_invariants=False)
        ctx.save_for_backward(nbr)
        ctx.rows = a.shape[0]
        return adjacency @ a

    @staticmethod
    def backward(ctx, grad):
        (nbr,) = ctx.saved_tensors
        columns = nbr.t().contiguous()
        grad_a = grad.new_zeros(ctx.rows, grad.shape[1])
        for column in columns:
            grad_a.index_add_(0, column, grad)
        return grad_a, None


def neighbour_sum(a: torch.Tensor, nbr: torch.Tensor) -> torch.Tensor:
    """See `NeighbourSum`."""
    return NeighbourSum.apply(a, nbr)


def edge_moments(a: torch.Tensor, b: torch.Tensor, nbr: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
    """(sum_ij u_ij, sum_ij u_ij^2), float64 (C,) each, over the N k edges u_ij = A[nbr_ij] + B_i:
    the moments BatchNorm's batch mean and variance over EdgeConv's edges are made of.

    Closed form with the in-degree d_p = #{(i, j): nbr_ij = p} and S = `neighbour_sum`(A):
    sum u = sum_p d_p A_p + k sum_i B_i, sum u^2 = sum_p d_p A_p^2 + 2 sum_i B_i S_i + k sum_i B_i^2,
    evaluated on A, B shifted by their (constant) means so the float32 sums do not cancel.
    A, B (N, C), nbr (N, k); gradients flow to A and B.
    """
    n, k = nbr.shape
    shift_a, shift_b = a.detach().mean(0), b.detach().mean(0)
    a0, b0 = a - shift_a, b - shift_b
    degree = torch.bincount(nbr.reshape(-1), minlength=a.shape[0]).to(a.dtype)
    first = (degree @ a0 + k * b0.sum(0)).double()
    second = (degree @ (a0 * a0) + 2 * (b0 * neighbour_sum(a0, nbr)).sum(0) + k * (b0 * b0).sum(0)).double()
    c, m = (shift_a + shift_b).double(), n * k
    return first + m * c, second + 2 * c * first + m * c * c


def first_argmax(z: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
    """max over dim 1 of z (r, k, C) and the first j attaining it, (r, C) each: `z.max(1)`,
    through amax and an equality mask (torch's indexed max over a middle dimension is slower)."""
    k = z.shape[1]
    values = z.amax(1)
    if k > 255:
        return values, z.max(1).indices
    hits = (z == values.unsqueeze(1)).view(torch.uint8)
    hits.mul_(torch.arange(k, 0, -1, dtype=torch.uint8).view(1, k, 1))
    return values, (k - hits.amax(1).long()).clamp_(max=k - 1)


@torch.no_grad()
def edge_extreme(a: torch.Tensor, nbr: torch.Tensor, sign: torch.Tensor) -> torch.Tensor:
    """Row of `a` that attains max_j sign_c a[nbr_ij, c], per point i and channel c.

    a (N, C), nbr (N, k), sign (C,) of +-1 -> (N, C) int64 rows of `a` (first j on ties). Since
    u_ij = a[nbr_ij] + b_i, the same row attains the extreme of u over j.
    """
    n, k = nbr.shape
    out = torch.empty(n, a.shape[1], dtype=torch.int64)
    signed = a * sign if bool((sign < 0).any()) else a
    for s, e in _blocks(n, block_rows(n, k, a.shape[1])):
        out[s:e] = nbr[s:e].gather(1, first_argmax(_gather(signed, nbr[s:e]))[1])
    return out


class EdgeMLPExtreme(torch.autograd.Function):
    """The second layer of a two-layer edge MLP and its max over neighbours, block by block.

    Inputs: P, Q (N, C) with the first layer's normalised edge value v_ij = P[nbr_ij] + Q_i
    (P = scale A, Q = scale B + shift); `slope` the LeakyReLU slope; W (C_out, C) the second
    Linear (no bias); sign (C_out,) of +-1, the sign of the second BatchNorm's scale; `stats`
    whether the sums of z and z^2 are wanted (training-mode BatchNorm).
    Outputs, with z_ij = W LeakyReLU(v_ij): z_pick (N, C_out), z_pick_ic = z_{i j* c} with
    j* = argmax_j sign_c z_ijc (first on ties); the float64 sums over all edges of z and of z^2,
    (C_out,) each (zeros when not `stats`).
    """

    @staticmethod
    def forward(ctx, p, q, nbr, slope, w, sign, stats):
        n, k = nbr.shape
        c_out = w.shape[0]
        flip = bool((sign < 0).any())
        picked = torch.empty(n, c_out, dtype=p.dtype)
        where = torch.empty(n, c_out, dtype=torch.int64)
        total = torch.zeros(c_out, dtype=torch.float64)
        squares = torch.zeros(c_out, dtype=torch.float64)
        for s, e in _blocks(n, block_rows(n, k, max(p.shape[1], c_out))):
            z = _block_z(p, q[s:e], nbr[s:e], slope, w)
            if stats:
                total += z.sum(0).double()
                squares += (z * z).sum(0).double()
            z = z.view(e - s, k, c_out)
            if flip:
                z.mul_(sign)
            values, where[s:e] = first_argmax(z)
            picked[s:e] = values.mul_(sign) if flip else values
        ctx.slope = slope
        ctx.save_for_backward(p, q, nbr, w, where)
        ctx.mark_non_differentiable(where)
        return picked, total, squares

    @staticmethod
    def backward(ctx, g_picked, g_total, g_squares):
        p, q, nbr, w, where = ctx.saved_tensors
        slope = ctx.slope
        n, k = nbr.shape
        c, c_out = p.shape[1], w.shape[0]
        grad_p, grad_q = torch.zeros_like(p), torch.empty_like(q)
        grad_w = torch.zeros(c_out, c, dtype=torch.float64)
        # d/dz of g_total . sum z + g_squares . sum z^2 = g_total + 2 g_squares z, one addmm.
        w_twice = w * (2 * g_squares).to(w.dtype).unsqueeze(1)
        g_total = g_total.to(p.dtype)
        for s, e in _blocks(n, block_rows(n, k, max(c, c_out))):
            r = e - s
            h = functional.leaky_relu_(_gather(p, nbr[s:e]).add_(q[s:e].unsqueeze(1)), slope).view(-1, c)
            dz = torch.addmm(g_total, h, w_twice.t()).view(r, k, c_out)
            dz.scatter_add_(1, where[s:e].unsqueeze(1), g_picked[s:e].unsqueeze(1))
            dz = dz.view(-1, c_out)
            grad_w += (dz.t() @ h).double()
            dv = torch.ops.aten.leaky_relu_backward(dz @ w, h, slope, True)
            grad_p.index_add_(0, nbr[s:e].reshape(-1), dv)
            grad_q[s:e] = dv.view(r, k, c).sum(1)
        return grad_p, grad_q, None, None, grad_w.to(w.dtype), None, None


def _block_z(p, q, nbr, slope, w) -> torch.Tensor:
    """z = W LeakyReLU(P[nbr_ij] + Q_i) for the edges of one block: (r k, C_out)."""
    v = _gather(p, nbr).add_(q.unsqueeze(1))
    return functional.leaky_relu_(v, slope).view(-1, p.shape[1]) @ w.t()


def edge_mlp_extreme(p, q, nbr, slope: float, w, sign, stats: bool):
    """See `EdgeMLPExtreme`."""
    return EdgeMLPExtreme.apply(p, q, nbr, slope, w, sign, stats)
