"""Speed of hand loading and grasp kinematics on the Allegro sphere example.

Prints the median time per call [µs] over repeats of:

- ``load_hand("allegro_right_hand")`` parsing the URDF (``cache=False``) and cached;
- ``load_scene`` of robots/allegro_sphere.yaml (YAML + validation);
- ``build_grasp(hand, scene)``: the whole construction (FK, Jacobians, G, limits);
- the kinematics alone: Pinocchio FK + frame Jacobians of the 4 contacts
  (``kinematics.contact_kinematics``), and the grasp matrix G from the contact frames.

    python benchmarks/kinematics.py [--repeat N]
"""

from __future__ import annotations

import argparse
import sys
import timeit
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from grasp_planner.analysis.kinematics import build_grasp, contact_kinematics  # noqa: E402
from grasp_planner.geometry.frames import grasp_matrix  # noqa: E402
from grasp_planner.io.object_file import load_scene  # noqa: E402
from grasp_planner.robot.hand import load_hand  # noqa: E402

EXAMPLE = ROOT / "robots" / "allegro_sphere.yaml"


def median_us(fn, repeat: int, number: int) -> float:
    """Median over ``repeat`` runs of the time per call [µs], ``number`` calls per run."""
    times = timeit.repeat(fn, repeat=repeat, number=number)
    return sorted(times)[len(times) // 2] / number * 1e6


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeat", type=int, default=15, help="timing runs per figure")
    args = parser.parse_args(argv)
    r = args.repeat

    cold = median_us(lambda: load_hand("allegro_right_hand", cache=False), r, 5)
    hand = load_hand("allegro_right_hand")
    cached = median_us(lambda: load_hand("allegro_right_hand"), r, 2000)
    scene_load = median_us(lambda: load_scene(EXAMPLE), r, 20)
    scene = load_scene(EXAMPLE)
    construct = median_us(lambda: build_grasp(hand, scene), r, 200)
    grasp = build_grasp(hand, scene)
    frames = [c.frame for c in scene.contacts]
    offsets = [c.offset for c in scene.contacts]
    kin = median_us(lambda: contact_kinematics(hand, grasp.q, frames, offsets), r, 500)
    positions = [c.position for c in grasp.contacts]
    rotations = [c.rotation for c in grasp.contacts]
    g_time = median_us(lambda: grasp_matrix(positions, rotations, grasp.dims, grasp.com), r, 2000)

    print(f"Allegro sphere example: {len(grasp.contacts)} contacts, G {grasp.G.shape}, "
          f"J {grasp.J.shape}; median of {r} runs, per call")
    print(f"  load_hand, parse URDF (cache=False)  {cold:10.1f} µs")
    print(f"  load_hand, cached                    {cached:10.2f} µs   "
          f"({cold / cached:,.0f}x faster)")
    print(f"  load_scene (YAML + validation)       {scene_load:10.1f} µs")
    print(f"  build_grasp(hand, scene)             {construct:10.1f} µs")
    print(f"    FK + 4 contact Jacobians           {kin:10.1f} µs")
    print(f"    grasp matrix G                     {g_time:10.1f} µs")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
