site_name: grasp_planner
site_description: Slip-margin grasp analysis for multi-finger hands with soft fingertips
docs_dir: docs
strict: true
nav:
  - Home: index.md
  - Using plan-grasp: usage.md
  - Command line: cli.md
  - Object file: object-file.md
  - Conventions: conventions.md
  - Report: report.md
  - Search and batch: search-and-batch.md
  - Simulation: mujoco.md
  - Physics: physics.md
  - Benchmarks: benchmarks.md
  - Architecture: architecture.md
  - Development: development.md
  - API reference: api.md
plugins:
  - search
  - mkdocstrings:
      handlers:
        python:
          options:
            docstring_style: google
            show_source: false
            show_root_heading: true
            show_signature_annotations: true
            separate_signature: true
            filters: ["!^_"]
exclude_docs: |
  make_figures.py
