"""Regenerate every image the docs show (run from anywhere: ``python docs/make_figures.py``).

- ``docs/report_allegro_sphere.png``, ``docs/report_allegro_box.png``: ``plan-grasp NAME
  --plot`` (the report figure) for the ball and the very-soft box grasp;
- ``docs/grasp_html.png``: a headless-Chromium screenshot of ``plan-grasp allegro_sphere
  --html`` (needs the ``viz`` extra, ``websockets`` and ``/usr/bin/chromium``);
- ``docs/limit_surfaces.png`` and ``docs/limit_curves_forces.png``: Figures 1 and 2 of
  ``benchmarks/limit_surfaces.py``;
- ``docs/disturbances.png``: ``benchmarks/disturbances.py --samples 100000 --figure``
  (the slowest, a few minutes; ``--skip-disturbances`` keeps the committed one).

Everything is deterministic (fixed disturbance seeds) apart from solver timings in titles
(there are none) and the browser's font rendering.
"""

from __future__ import annotations

import argparse
import os
import subprocess
import sys
import tempfile
from pathlib import Path

os.environ.setdefault("MPLBACKEND", "Agg")
ROOT = Path(__file__).resolve().parents[1]
DOCS = ROOT / "docs"
sys.path.insert(0, str(ROOT))
sys.path.insert(0, str(ROOT / "benchmarks"))


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--skip-disturbances", action="store_true",
                        help="keep docs/disturbances.png (its Monte Carlo takes minutes)")
    args = parser.parse_args(argv)

    import limit_surfaces  # benchmarks/limit_surfaces.py

    from grasp_planner.analysis.planner import analyse
    from grasp_planner.io.catalog import find_example
    from grasp_planner.viz import browser
    from grasp_planner.viz.html_view import write_html
    from grasp_planner.viz.plotting import plot_result

    limit_surfaces.figure(DOCS / "limit_surfaces.png")
    limit_surfaces.figure2(DOCS / "limit_curves_forces.png")
    result = analyse("allegro_right_hand", find_example("allegro_sphere"))
    plot_result(result, DOCS / "report_allegro_sphere.png")
    plot_result(analyse("allegro_right_hand", find_example("allegro_box")),
                DOCS / "report_allegro_box.png")
    with tempfile.TemporaryDirectory() as tmp:
        page = Path(tmp) / "grasp.html"
        write_html(result, page)
        png, errors = browser.render(page.as_uri(), ready=browser.PLOTLY_READY,
                                     width=1200, height=760)
    if errors:
        raise SystemExit(f"the page logged errors: {errors}")
    (DOCS / "grasp_html.png").write_bytes(png)
    if not args.skip_disturbances:
        subprocess.run([sys.executable, str(ROOT / "benchmarks" / "disturbances.py"),
                        "--samples", "100000", "--figure", str(DOCS / "disturbances.png"),
                        "--no-timing"], check=True, stdout=subprocess.DEVNULL)
    for name in ("report_allegro_sphere", "report_allegro_box", "grasp_html", "limit_surfaces",
                 "limit_curves_forces", "disturbances"):
        print(DOCS / f"{name}.png")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
