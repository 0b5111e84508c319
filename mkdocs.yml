# The documentation site: `make docs` builds it into site/ (tests/test_docs.py builds it
# with --strict, so a broken page, link or anchor fails the suite). Offline: no web
# fonts, no plugin that fetches anything.
site_name: smcsq
site_description: Sliding mode control of non-square MIMO systems via squaring transforms
docs_dir: docs
site_dir: site
# Not pages: the build's hooks, the example script (run by the test suite) and the
# table a generator owns (included into performance.md).
exclude_docs: |
  hooks.py
  example.py
  performance_table.md
hooks:
  - docs/hooks.py
theme:
  name: material
  font: false
  features:
    - navigation.sections
    - navigation.top
    - content.code.copy
plugins:
  - search
  - mkdocstrings:
      handlers:
        python:
          paths: [src]
          options:
            docstring_style: numpy
            show_source: false
            show_root_heading: true
            show_root_full_path: false
            members_order: source
            heading_level: 3
markdown_extensions:
  - admonition
  - attr_list
  - tables
  - toc:
      permalink: true
  - pymdownx.highlight
  - pymdownx.superfences
validation:
  omitted_files: warn
  absolute_links: warn
  unrecognized_links: warn
  anchors: warn
nav:
  - Home: index.md
  - Getting started: getting-started.md
  - Guide:
      - Method and guarantees: method.md
      - Models: models.md
      - The whole aircraft: aircraft.md
      - Turbulence and disturbances: disturbances.md
      - Delays, margins, reconfiguration: delays.md
      - Sensors and estimation: estimation.md
      - Uncertainty, Monte Carlo, tuning: uncertainty.md
      - Sweeps: sweeps.md
      - Running on a cluster: cluster.md
      - How it simulates: simulation.md
      - Outputs: outputs.md
      - Reproducing the thesis: thesis.md
      - "The thesis's claims under real limits": realistic.md
  - Reference:
      - Commands: reference/commands.md
      - Scenario files: reference/scenario.md
      - Sweep files: reference/sweep.md
      - Tune files: reference/tune.md
      - Python API guide: api.md
      - Python API reference: reference/python.md
  - Performance: performance.md
  - Development: development.md
  - Architecture: architecture.md
  - Changelog: changelog.md
