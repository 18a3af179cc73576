"""Batch planning: many grasps on a Dask cluster, streamed to a resumable Parquet dataset.

``plan-grasp batch MANIFEST --out RESULTS.parquet`` (:mod:`grasp_planner.cli.batch`) reads
a manifest of jobs (:mod:`.manifest`), plans them on Dask workers that keep their hands loaded
(:mod:`.worker`), writes each finished task as one atomic Parquet part (:mod:`.store`)
from the driver (:mod:`.runner`) and ends with a summary (:mod:`.summary`). Needs the
``batch`` extra (dask[distributed], pyarrow), imported only here.

Python API::

    from grasp_planner.batch import load_manifest, run_batch
    stats = run_batch(load_manifest("batch.yaml"), "results.parquet", workers=2)
"""

from grasp_planner.batch.manifest import Manifest, expand, load_manifest
from grasp_planner.batch.runner import RunStats, run_batch
from grasp_planner.batch.worker import replan_row

__all__ = ["Manifest", "RunStats", "expand", "load_manifest", "replan_row", "run_batch"]
