# The documentation site: the guides of docs/ and an API reference built from the numpydoc
# docstrings by mkdocstrings. CI builds it with `mkdocs build --strict` (every warning fails).
site_name: receptance
site_description: Receptance-based active vibration control with input delay and dead-zone compensation
docs_dir: docs
site_dir: .cache/site
use_directory_urls: false
theme:
  name: mkdocs
nav:
  - Home: index.md
  - Guides:
      - Case files: case-files.md
      - Figures of Chapter 4: figures.md
      - Results (plot, pandas, xarray): results.md
      - Sweeps: sweeps.md
      - Export (C, JSON, MAT): export.md
      - Measured FRFs: frf.md
      - Dead zone: deadzone.md
      - Saturation, backlash, chains: nonlinearities.md
      - Predictors: predictor.md
      - The closed loop: closed-loop.md
      - Where a user waits: performance.md
      - Architecture: architecture.md
  - Validation:
      - Printed vs computed: validation.md
      - Errata and findings: errata.md
  - API reference:
      - Overview: api/index.md
      - Models: api/models.md
      - Control: api/control.md
      - Simulation: api/simulation.md
      - Studies: api/studies.md
      - Run, report, plots: api/interface.md
      - Errors: api/errors.md
      - Other modules: api/other.md
hooks:
  - mkdocs_hooks.py  # api/other.md: every module no page of docs/api/ shows
plugins:
  - search
  - mkdocstrings:
      default_handler: python
      handlers:
        python:
          paths: [src]
          options:
            docstring_style: numpy
            show_source: false
            show_root_heading: true
            show_root_full_path: true
            members_order: source
            filters: ["!^_"]
            show_if_no_docstring: false
            heading_level: 2
markdown_extensions:
  - toc:
      permalink: true
  - tables
  - admonition
