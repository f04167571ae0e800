site_name: optdesign
site_description: Design optimisation of robot base placement and end-effector geometry for robotic tele-echography
docs_dir: docs
strict: true

theme:
  name: material
  features:
    - navigation.sections
    - navigation.top
    - content.code.copy
  palette:
    - scheme: default

markdown_extensions:
  - admonition
  - tables
  - toc:
      permalink: true
  - pymdownx.arithmatex:
      generic: true
  - pymdownx.superfences
  - pymdownx.highlight

plugins:
  - search
  - mkdocstrings:
      default_handler: python
      handlers:
        python:
          paths: [.]
          options:
            docstring_style: google
            docstring_options:
              warn_missing_types: false
            show_source: false
            show_root_heading: true
            show_submodules: true
            members_order: source
            filters: ["!^_"]
            heading_level: 2

nav:
  - Home: index.md
  - User guide:
      - Method: method.md
      - Reading the papers: readings.md
      - Reproducibility: reproducibility.md
      - Files: files.md
      - Key reference: reference/keys.md
      - Outputs: outputs.md
      - Simulators: simulators.md
      - Sweeps and Dask: sweeps.md
      - Benchmarks: benchmarks.md
      - Package layers: layers.md
      - Fidelity: fidelity.md
  - API reference:
      - Overview: api/index.md
      - Command line and benchmarks: api/cli.md
      - Simulators and sweeps: api/sim.md
      - Studies, export, viewer: api/study.md
      - Optimisation: api/optimize.md
      - Design problem: api/problem.md
      - Clearance proxy: api/clearance.md
      - Collision checking: api/collision.md
      - Inverse kinematics: api/ik.md
      - Indices: api/indices.md
      - Kinematics: api/kinematics.md
      - Robots, patient, results format: api/data.md
      - Foundations: api/base.md

extra_javascript:
  - javascripts/mathjax.js
  - https://unpkg.com/mathjax@3/es5/tex-mml-chtml.js
