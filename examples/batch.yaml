# A batch manifest: `plan-grasp batch examples/batch.yaml --out results.parquet`.
# Paths are relative to this file's folder; `object` may also be a glob pattern
# (e.g. grasps/*.yaml: one grasp per file). See grasp_planner/batch/manifest.py.
defaults:
  samples: 1000          # disturbance samples per grasp (the object files say 10000)
jobs:
  - id: sphere
    object: ../robots/allegro_sphere.yaml
  - id: box
    object: ../robots/allegro_box.yaml
  - id: cylinder
    object: ../robots/allegro_cylinder.yaml
  - id: tri
    object: ../robots/tri_hand_sphere.yaml
  - id: sphere-ellipse   # the same grasp with another limit-surface model and objective
    object: ../robots/allegro_sphere.yaml
    model: ellipse
    objective: max_margin
