# A batch manifest for `plan-grasp batch examples/batch.yaml --out results.parquet`.
# Paths are relative to this file's folder. See grasp_planner/batch/manifest.py.
defaults:
  samples: 1000          # disturbance samples per grasp (the object files say 10000)
jobs:
  - id: examples         # every bundled object file, one grasp each
    object: ../robots/*.yaml
  - id: sphere-ellipse   # one file with another limit-surface model and objective
    object: ../robots/allegro_sphere.yaml
    model: ellipse
    objective: max_margin
