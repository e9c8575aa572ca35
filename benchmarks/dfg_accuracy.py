"""DFG table: error and time for each method and sample count (128 x 128 unless --size).

The reference is the quadrature at 16x the default samples over every texel, which the test
suite checks against scipy's adaptive quadrature to 1e-6 (tests/ibl/test_dfg.py). Times are
wall-clock, best of --repeat runs, this machine.

Run by hand: python benchmarks/dfg_accuracy.py [--size 128] [--cloth]
"""

from __future__ import annotations

import argparse
import time

import numpy as np

from pbrtool.ibl import dfg


def timed(function, repeat):
    best, result = float("inf"), None
    for _ in range(repeat):
        start = time.perf_counter()
        result = function()
        best = min(best, time.perf_counter() - start)
    return best, result


def main() -> None:
    parser = argparse.ArgumentParser()
    parser.add_argument("--size", type=int, default=128)
    parser.add_argument("--cloth", action="store_true")
    parser.add_argument("--repeat", type=int, default=3)
    args = parser.parse_args()
    size, cloth = args.size, args.cloth
    reference = dfg.bake(size, cloth=cloth, quality=dfg.DfgQuality("quadrature", 16 * dfg.DEFAULT_SAMPLES))
    names = ["x", "y", "cloth"][: reference.shape[-1]]
    print(f"DFG {size}x{size}{' + cloth' if cloth else ''}; error vs 16x quadrature; best of {args.repeat}")
    print(f"| method | samples/texel | max abs error ({', '.join(names)}) | RMS error (max channel) "
          "| time (s) | samples/s |")
    print("|---|---|---|---|---|---|")
    runs = [("quadrature", n) for n in (64, 144, 196, 256, 400, 576, 1024, 2304)]
    runs += [("mc", n) for n in (256, 1024, 4096, 16384)]
    for method, samples in runs:
        quality = dfg.DfgQuality(method, samples)
        seconds, table = timed(lambda q=quality: dfg.bake(size, cloth=cloth, quality=q), args.repeat)
        error = np.abs(table - reference)
        worst = ", ".join(f"{e:.1e}" for e in error.max(axis=(0, 1)))
        rms = np.sqrt(np.mean(error**2, axis=(0, 1))).max()
        rate = size * size * samples * (2 if cloth else 1) / seconds
        default = " (default)" if samples == dfg.default_samples(method, cloth) else ""
        print(f"| {method}{default} | {samples} | {worst} | {rms:.1e} | {seconds:.3f} | {rate:.2e} |")


if __name__ == "__main__":
    main()
