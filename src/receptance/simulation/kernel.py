"""Compiled (numba) closed loop: the whole simulation loop over blocks of scenarios.

Floor 3 helper of :mod:`receptance.simulation.simulate`. Per base step: sensors (+ noise),
the packed controller (:func:`receptance.control.compiled.ctl_call`) every ``c_steps``, the
true dead zone, recording, the true delay line and the exact ZOH plant step, with the
same arithmetic, in the same order, as the numpy engine. :func:`run_loop` advances blocks
of scenarios over a range of base steps (releasing the GIL); :func:`run_blocks` runs the
blocks on one thread per CPU.
"""

from __future__ import annotations

from typing import Any

import numba as nb
import numpy as np

from receptance.control.compiled import (
    E_NONE,
    E_REF15,
    E_UIO,
    H_EKIND,
    H_M,
    H_N,
    H_RATIO,
    S_HU,
    S_HV,
    S_HXDF,
    S_HXF,
    S_L,
    S_MEAS,
    S_OM,
    S_R,
    S_UBAR,
    ctl_call,
)

__all__ = ["BLOCK", "run_blocks", "run_loop"]

#: the most scenarios per block of the loop kernel: :func:`run_blocks` splits a batch into
#: about one block per thread, at most this wide (every inner loop runs over a block, so a
#: wide block spreads the loop overhead of each matrix entry over more scenarios; 256 was
#: the fastest of 64-512 for 1,000 Test case I scenarios on 2 threads)
BLOCK = 256


@nb.njit(cache=True, nogil=True)
def run_loop(blk0, blk1, bs, j0, j1, total, c_steps, rec_steps, h, limit,  # pragma: no cover
             xi, xnew, uhat, tline, app, gtmp, okr, D, right, left, PAd, PBu, shared,
             noise, nidx, sidx, exc_tab, div, div_at, div_step,
             rx, rxd, rv, ru, rub, rxf, rxdf, rr_, rl_, rom, S, P, I):
    """Advance the blocks ``blk0:blk1`` of ``bs`` scenarios over the steps ``j0 <= j < j1``.

    Per step (see :func:`receptance.simulation.simulate.simulate`): sensors (+ noise), the
    controller every ``c_steps``, the true dead zone, recording every ``rec_steps``,
    the true delay line and the exact ZOH plant step with divergence detection.
    """
    B = xi.shape[1]
    n, m, ratio, ekind = I[H_N], I[H_M], I[H_RATIO], I[H_EKIND]
    N = 2 * n
    L = tline.shape[0]
    o_meas, o_ub, o_hv, o_hu = I[S_MEAS], I[S_UBAR], I[S_HV], I[S_HU]
    o_hxf, o_hxdf, o_r, o_l, o_om = I[S_HXF], I[S_HXDF], I[S_R], I[S_L], I[S_OM]
    has_noise = nidx.shape[0] > 0
    for blk in range(blk0, blk1):
        b0 = blk * bs
        b1 = min(B, b0 + bs)
        ub0, ub1 = nb.uint64(b0), nb.uint64(b1)
        # wrapping counters instead of a division per step: j % c_steps, j % rec_steps, j % L
        cc, rc, pos = j0 % c_steps, j0 % rec_steps, j0 % L
        for j in range(j0, j1):
            # ---- sensors
            if has_noise:
                q = nidx[j]
                for i in range(N):
                    mi = nb.uint64(o_meas + i)
                    for b in range(ub0, ub1):
                        S[mi, b] = xi[i, b] + noise[q, sidx[b], i]
            elif b1 - b0 == 1:
                for i in range(N):
                    S[nb.uint64(o_meas + i), ub0] = xi[i, ub0]
            else:
                for i in range(N):
                    mi = nb.uint64(o_meas + i)
                    for b in range(ub0, ub1):
                        S[mi, b] = xi[i, b]
            # ---- controller (Controller.step) and the true dead zone
            if cc == 0:
                k = j // c_steps
                exc = exc_tab[k // ratio] if k % ratio == 0 else 0.0
                ctl_call(S, P, I, b0, b1, k, exc)
                for i in range(m):
                    hi, ui = nb.uint64(o_hu + i), nb.uint64(o_ub + i)
                    for b in range(ub0, ub1):
                        u = S[hi, b]
                        if not np.isfinite(u):
                            u = 0.0
                        uhat[i, b] = u
                        c = u
                        if c < -left[i, b]:
                            c = -left[i, b]
                        if c > right[i, b]:
                            c = right[i, b]
                        S[ui, b] = u - c
            # ---- record
            if rc == 0:
                kr_ = j // rec_steps
                for b in range(ub0, ub1):
                    for i in range(n):
                        rx[kr_, b, i] = xi[i, b]
                        rxd[kr_, b, i] = xi[n + i, b]
                        rxf[kr_, b, i] = S[o_hxf + i, b]
                        rxdf[kr_, b, i] = S[o_hxdf + i, b]
                    for i in range(m):
                        rv[kr_, b, i] = S[o_hv + i, b]
                        ru[kr_, b, i] = uhat[i, b]
                        rub[kr_, b, i] = S[o_ub + i, b]
                        if ekind != E_NONE:
                            rr_[kr_, b, i] = S[o_r + i, b]
                            rl_[kr_, b, i] = S[o_l + i, b]
                        if ekind == E_UIO or ekind == E_REF15:
                            rom[kr_, b, i] = S[o_om + i, b]
            if j == total:
                break
            cc = cc + 1 if cc + 1 < c_steps else 0
            rc = rc + 1 if rc + 1 < rec_steps else 0
            # ---- true delay line and the exact plant step
            if j > j0:
                pos = pos + 1 if pos + 1 < L else 0
            for i in range(m):
                ui = nb.uint64(o_ub + i)
                for b in range(ub0, ub1):
                    tline[pos, i, b] = S[ui, b]
            for i in range(m):
                for b in range(ub0, ub1):
                    q_ = pos - D[b]
                    app[i, b] = tline[q_ + L if q_ < 0 else q_, i, b]
            if b1 - b0 == 1:  # one scenario: accumulate in registers (same order)
                pb = nb.uint64(0) if shared else ub0
                ok = True
                for i in range(N):
                    a_ = 0.0
                    for jj in range(N):
                        a_ += PAd[i, jj, pb] * xi[jj, ub0]
                    g_ = 0.0
                    for jj in range(m):
                        g_ += PBu[i, jj, pb] * app[jj, ub0]
                    xnew[i, ub0] = a_ + g_
                    if not (abs(xnew[i, ub0]) <= limit):
                        ok = False
                if not div[ub0]:
                    if ok:
                        for i in range(N):
                            xi[i, ub0] = xnew[i, ub0]
                    else:
                        div[ub0] = True
                        div_at[ub0] = j * h + h
                        div_step[ub0] = j
                continue
            for i in range(N):
                for b in range(ub0, ub1):
                    xnew[i, b] = 0.0
                    gtmp[i, b] = 0.0
                if shared:
                    for jj in range(N):
                        a_ = PAd[i, jj, 0]
                        for b in range(ub0, ub1):
                            xnew[i, b] += a_ * xi[jj, b]
                    for jj in range(m):
                        a_ = PBu[i, jj, 0]
                        for b in range(ub0, ub1):
                            gtmp[i, b] += a_ * app[jj, b]
                else:
                    for jj in range(N):
                        for b in range(ub0, ub1):
                            xnew[i, b] += PAd[i, jj, b] * xi[jj, b]
                    for jj in range(m):
                        for b in range(ub0, ub1):
                            gtmp[i, b] += PBu[i, jj, b] * app[jj, b]
                for b in range(ub0, ub1):
                    xnew[i, b] = xnew[i, b] + gtmp[i, b]
            for b in range(ub0, ub1):
                okr[b] = 1.0
            for i in range(N):
                for b in range(ub0, ub1):
                    if not (abs(xnew[i, b]) <= limit):
                        okr[b] = 0.0
            # mark the newly diverged, then take the new state where okr stays 1 (not
            # diverged): a select over the block, row by row (it vectorises)
            for b in range(ub0, ub1):
                if div[b]:
                    okr[b] = 0.0
                elif not (okr[b] > 0.5):
                    div[b] = True
                    div_at[b] = j * h + h
                    div_step[b] = j
            for i in range(N):
                for b in range(ub0, ub1):
                    x_ = xi[i, b]
                    xi[i, b] = xnew[i, b] if okr[b] > 0.5 else x_


def run_blocks(*args: Any, threads: int | None = None, loop: Any = None) -> None:
    """:func:`run_loop` over every block of scenarios, the blocks shared among threads.

    The kernel releases the GIL (``nogil``), so each thread runs its blocks at full speed.

    Parameters
    ----------
    *args
        The arguments of :func:`run_loop` after its block arguments (``j0, j1, ...``).
    threads : int, optional
        Threads (default: the CPUs this process may use; at most one per block).
    loop : callable, optional
        A specialised driver of :mod:`receptance.simulation.kernel_gen`, ``loop(b_start, b_end,
        *args)``, to run instead, the scenarios split evenly among the threads.
    """
    import os
    from concurrent.futures import ThreadPoolExecutor

    B = args[7].shape[1]  # xi
    if threads is None:
        threads = len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else (
            os.cpu_count() or 1)
    threads = max(1, min(int(threads), B))
    if loop is not None:  # scenarios split evenly (small batches: one thread)
        count = B
        threads = 1 if B < 8 else threads

        def call(a: int, b: int) -> None:
            loop(a, b, *args)
    else:
        bs = min(BLOCK, -(-B // threads))  # about one block per thread, at most BLOCK wide
        count = -(-B // bs)
        threads = min(threads, count)

        def call(a: int, b: int) -> None:
            run_loop(a, b, bs, *args)
    if threads == 1:
        call(0, count)
        return
    edges = np.linspace(0, count, threads + 1).round().astype(int)
    with ThreadPoolExecutor(threads) as pool:
        futs = [pool.submit(call, int(a), int(b))
                for a, b in zip(edges[:-1], edges[1:], strict=True)]
        for f in futs:
            f.result()
