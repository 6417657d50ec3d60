#!/usr/bin/env python3
"""The cost model of `vge render --distributed` (docs/distributed.md): per-rank render time
from measured sample rates, radix-k compositing time from the bytes and rounds it moves, and
memory per rank from the measured bytes per voxel. Prints the prediction table for 16-1024
ranks on 2048^3 and 8192^3 volumes at 1024^2 and 4096^2 images.

Every input is a flag; the defaults are what docs/distributed.md measured on this project's
2-core machine and the assumptions it states (a node of 64 cores, a 100 Gb/s network).

    python3 scripts/distributed-model.py [--samples-per-core-s R] [--sigma S] ...
"""

import argparse
import math


def radix_rounds(p, k):
    """Radix-k's rounds for p ranks: p's prime factors merged while the product stays <= k."""
    primes, m, q = [], p, 2
    while m > 1:
        if q * q > m:
            primes.append(m)
            break
        if m % q == 0:
            primes.append(q)
            m //= q
        else:
            q += 1
    out = []
    for f in primes:
        if out and out[-1] * f <= max(k, 2):
            out[-1] *= f
        else:
            out.append(f)
    return out or [1]


def composite_s(pixels, rounds, a):
    """Seconds of radix-k with `rounds` over `pixels` of 16-byte parts, then the gather."""
    t, region, p = 0.0, float(pixels), 1
    for k in rounds:
        if k > 1:
            moved = region * (k - 1) / k
            t += (k - 1) * a.latency + moved * 16 / a.bandwidth + moved * a.merge_ns * 1e-9 / a.merge_threads
            region /= k
        p *= k
    # The gather: rank 0 takes every other rank's region.
    t += (p - 1) * a.latency + pixels * (1 - 1 / p) * 16 / a.bandwidth
    return t


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--samples-per-core-s", type=float, default=46e6,
                    help="samples a core takes per second (measured: engine-semi_512)")
    ap.add_argument("--sigma", type=float, default=0.17,
                    help="samples per hit ray per voxel of the volume's edge (engine-semi_512)")
    ap.add_argument("--hit", type=float, default=0.88, help="fraction of the image's rays that hit")
    ap.add_argument("--inflation", type=float, default=2.0,
                    help="samples of all bricks over the single process's (sort-last: each brick "
                         "terminates and refines on its own; measured 1.97 on 4 ranks)")
    ap.add_argument("--imbalance", type=float, default=1.4,
                    help="the slowest rank's samples over the mean (measured on 4 ranks)")
    ap.add_argument("--cores", type=int, default=64, help="cores per rank (a node)")
    ap.add_argument("--bandwidth", type=float, default=12.5e9, help="bytes/s a rank sends")
    ap.add_argument("--latency", type=float, default=2e-6, help="seconds per message")
    ap.add_argument("--merge-ns", type=float, default=2.6,
                    help="ns per merged part (measured: cargo bench --bench merge)")
    ap.add_argument("--bytes-per-voxel", type=float, default=5.9,
                    help="renderer bytes per voxel at its peak, 8-bit data (measured; 16-bit: 8.0)")
    ap.add_argument("--merge-threads", type=float, default=16,
                    help="the merge's speed-up over a rank's threads (memory-bound: an assumption)")
    ap.add_argument("--k", type=int, default=4, help="radix-k's largest round (vge's --radix)")
    a = ap.parse_args()

    print("| volume | image | ranks | rounds | render s | composite s (radix-k) | binary swap s | "
          "direct send s | frames/s | GiB a rank |")
    print("|---|---|---|---|---|---|---|---|---|---|")
    for n in (2048, 8192):
        for w in (1024, 4096):
            for p in (16, 64, 256, 1024):
                pixels = w * w
                samples = pixels * a.hit * a.sigma * n * (a.inflation if p > 1 else 1.0)
                render = samples / (p * a.cores * a.samples_per_core_s) * a.imbalance
                rk = radix_rounds(p, a.k)
                c_rk = composite_s(pixels, rk, a)
                c_bs = composite_s(pixels, radix_rounds(p, 2), a)
                c_ds = composite_s(pixels, [p], a)
                side = n / p ** (1 / 3)
                ghost = ((side + 6) / side) ** 3
                mem = a.bytes_per_voxel * n ** 3 / p * ghost / 2 ** 30
                fps = 1 / (render + c_rk)
                print(f"| {n}^3 | {w}^2 | {p} | {rk} | {render:.3f} | {c_rk:.4f} | {c_bs:.4f} | "
                      f"{c_ds:.4f} | {fps:.1f} | {mem:.1f} |")


if __name__ == "__main__":
    main()
