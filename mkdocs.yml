site_name: taichi-rods
site_description: A batched Cosserat rod simulator for biohybrid soft robots, validated against Aydin et al., PNAS 2019
strict: true
theme:
  name: material
  features:
    - navigation.sections
    - content.code.copy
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
            show_source: false
            show_root_heading: true
            heading_level: 3
            docstring_style: sphinx
            show_signature_annotations: true
            separate_signature: true
nav:
  - Home: index.md
  - Getting started: getting-started.md
  - The model and its equations: model.md
  - The implicit integrator: implicit.md
  - Design file reference: design-file.md
  - Validation cases: validation.md
  - Reading the validation results: validation-notes.md
  - Sweeps, Dask and dask-jobqueue: sweeps.md
  - Calibrating to an experiment: fit.md
  - Faults and exit codes: faults.md
  - Performance: performance.md
  - Architecture: architecture.md
  - API: api.md
extra_javascript:
  - javascripts/mathjax.js
  - https://cdn.jsdelivr.net/npm/mathjax@3/es5/tex-mml-chtml.js
