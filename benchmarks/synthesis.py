"""Grasp-search throughput and quality: candidates/s, verified grasps/s, best α vs N.

Run: ``python benchmarks/synthesis.py [--n 200] [--workers W] [--seed 0] [FILE ...]``
(default: the Allegro ball, box and cylinder of robots/ and the hex-prism mesh of
robots/search/). For each object file it runs one search of n candidates and prints

- candidates per second and *verified* grasps per second (candidates that hold: placed
  on the surface, collision-free by coal, in force closure, forces optimised and
  checked, disturbances evaluated), and the count per fate;
- best α vs N: candidate i does not depend on n, so the first N candidates are a
  search of N; the n candidates are cut into n // N disjoint blocks of N: the share of
  blocks that found a holding grasp, and the best (smallest) max α of the holding
  grasps of each such block (median, min, max over the blocks), and likewise the best
  margin (the default ranking).

Anchor: BODex (Chen et al., ICRA 2025) reports about 49 synthesised grasps per second on
an RTX 3090 GPU; the figures here are for this machine's CPU cores, with every grasp
verified by the full analysis (BODex's grasps are not collision-checked against the
URDF links and force-optimised in the same way, so the comparison is only indicative).
"""

from __future__ import annotations

import argparse
import math
import os
import sys
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

from grasp_planner import load_hand, load_scene, search_grasps  # noqa: E402

DEFAULT_FILES = [ROOT / "robots" / "allegro_sphere.yaml", ROOT / "robots" / "allegro_box.yaml",
                 ROOT / "robots" / "allegro_cylinder.yaml",
                 ROOT / "robots" / "search" / "allegro_hex_prism.yaml"]
BODEX_GRASPS_PER_S = 49.0


def _blocks(values: list[float | None], size: int,
            best) -> tuple[float, float, float, float] | None:
    """(median, min, max) over disjoint blocks of ``size`` of the best value per block (blocks
    with a holding grasp), and the share of blocks that have one."""
    out = []
    for start in range(0, len(values) - size + 1, size):
        block = [v for v in values[start:start + size] if v is not None]
        out.append(best(block) if block else math.nan)
    if not out:
        return None
    arr = np.array(out)
    found = float(np.mean(np.isfinite(arr)))
    if found == 0.0:
        return math.nan, math.nan, math.nan, 0.0
    return float(np.nanmedian(arr)), float(np.nanmin(arr)), float(np.nanmax(arr)), found


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("files", nargs="*", type=Path, default=DEFAULT_FILES)
    parser.add_argument("--n", type=int, default=200)
    parser.add_argument("--workers", type=int, default=os.cpu_count() or 1)
    parser.add_argument("--seed", type=int, default=0)
    args = parser.parse_args(argv)
    print(f"{os.cpu_count()} cores, {args.workers} workers, n = {args.n}, seed {args.seed}; "
          f"anchor BODex ~{BODEX_GRASPS_PER_S:g} grasps/s (RTX 3090)")
    for path in args.files:
        scene = load_scene(path)
        hand = load_hand(scene.robot)
        result = search_grasps(hand, scene, args.n, seed=args.seed, workers=args.workers)
        counts = result.counts()
        holds = counts["holds"]
        print(f"\n{path.relative_to(ROOT) if path.is_relative_to(ROOT) else path}: "
              f"{args.n} candidates in {result.elapsed:.1f} s = "
              f"{args.n / result.elapsed:.2f} candidates/s, {holds} verified grasps = "
              f"{holds / result.elapsed:.3f} grasps/s ({holds / args.n:.0%} of candidates)")
        print("  fates: " + ", ".join(f"{k} {v}" for k, v in counts.items()))
        alphas = [c.max_alpha if c.holds else None for c in result.candidates]
        margins = [c.score if c.holds else None for c in result.candidates]
        print("   N   blocks  found   best max α (median [min, max])"
              "   best margin [N] (median [min, max])")
        for size in (s for s in (1, 2, 5, 10, 20, 50, 100, 200, 500, 1000) if s <= args.n):
            a = _blocks(alphas, size, min)
            m = _blocks(margins, size, max)
            if a is not None and m is not None:
                print(f"  {size:4d} {args.n // size:6d}  {a[3]:5.0%}   {a[0]:.4f} [{a[1]:.4f}, "
                      f"{a[2]:.4f}]              {m[0]:.3f} [{m[1]:.3f}, {m[2]:.3f}]")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
