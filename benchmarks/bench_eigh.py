"""The eigendecomposition of one Kronecker factor in float64 against float32, by the factor's side.

K-FAC refreshes every factor's eigendecomposition every ``inv_update_freq`` steps, at a cost that grows with the
cube of the side: on wide layers (Humanoid's (256, 256) networks, 348 observations) it is a large share of
``train()``. ``KFACOptimizer(float32_eigh_dim=256)``, the default, decomposes factors of side 256 or more in
float32. For each side this times ``torch.linalg.eigh`` of a factor-like matrix (the Gram matrix of 2048
correlated rows, as an A factor is) in both precisions, interleaved, on one torch thread, and gives the
relative error of the damped solve (A + λI)⁻¹ v that preconditioning rests on, against float64.

    python benchmarks/bench_eigh.py [--sides 65 129 257 349 513 1025] [--rounds 15]
"""

from __future__ import annotations

import argparse
import os
import platform
import statistics
import time

import torch


def factor(side: int, generator: torch.Generator) -> torch.Tensor:
    rows = torch.randn(2048, side, generator=generator) @ torch.randn(side, side, generator=generator) / side**0.5
    return (rows.T @ rows / 2048).float()


def solve(matrix: torch.Tensor, dtype: torch.dtype, vector: torch.Tensor, damping: float) -> torch.Tensor:
    eigvals, eigvecs = torch.linalg.eigh(matrix.to(dtype))
    eigvals, eigvecs = eigvals.clamp(min=0).double(), eigvecs.double()
    return eigvecs @ ((eigvecs.T @ vector) / (eigvals + damping))


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--sides", type=int, nargs="+", default=[65, 129, 257, 349, 513, 1025])
    parser.add_argument("--rounds", type=int, default=15, help="timed rounds per side, the precisions interleaved")
    parser.add_argument("--damping", type=float, default=1e-2)
    args = parser.parse_args()
    torch.set_num_threads(1)
    generator = torch.Generator().manual_seed(0)
    print(f"machine: {platform.node()} {platform.processor() or platform.machine()}, {os.cpu_count()} cores; ", end="")
    print(f"torch {torch.__version__}, one thread")
    print("| side | eigh float64 (median) | eigh float32 (median) | float32 / float64 | solve error of float32 (relative) |")
    print("|---|---|---|---|---|")
    for side in args.sides:
        matrix = factor(side, generator)
        times: dict[torch.dtype, list[float]] = {torch.float64: [], torch.float32: []}
        for _ in range(args.rounds + 1):  # the first round warms up
            for dtype in times:
                start = time.perf_counter()
                torch.linalg.eigh(matrix.to(dtype))
                times[dtype].append(time.perf_counter() - start)
        f64, f32 = (statistics.median(times[d][1:]) * 1e3 for d in (torch.float64, torch.float32))
        vector = torch.randn(side, dtype=torch.float64, generator=generator)
        exact = solve(matrix, torch.float64, vector, args.damping)
        error = float((solve(matrix, torch.float32, vector, args.damping) - exact).norm() / exact.norm())
        print(f"| {side} | {f64:.2f} ms | {f32:.2f} ms | {f32 / f64:.2f} | {error:.1e} |")


if __name__ == "__main__":
    main()
