# The documentation site. `make docs` builds it into site/: strict (a broken link or anchor, a
# page missing from the nav, a docstring griffe cannot parse fail the build) and offline
# (material's own search, no fonts or scripts from elsewhere). tests/docs/ checks the result.
site_name: skysense
site_description: Cloud detection for UAV sense and avoid
docs_dir: docs
site_dir: site
strict: true
use_directory_urls: false   # pages work when opened from file:// as well
hooks:
  - docs/_hooks/pages.py    # generates tutorial.md, cli.md (each --help), api/*.md, measured/results.md
exclude_docs: |
  _hooks/
  _figures/
  assets/iframe-worker/README.md
extra:
  # the offline plugin would load this file:// search shim from unpkg.com: the copy here instead
  polyfills:
    - assets/iframe-worker/shim.js

theme:
  name: material
  font: false               # no Google Fonts: the system's fonts, no network
  features:
    - navigation.sections
    - navigation.indexes
    - navigation.top
    - content.code.copy
    - search.highlight
  palette:
    scheme: default
    primary: indigo

plugins:
  - search
  - offline                 # search without a server, links that work from file://
  - mkdocstrings:
      default_handler: python
      handlers:
        python:
          paths: [src]
          options:
            docstring_style: google
            show_submodules: true
            show_source: false
            show_root_heading: false
            show_if_no_docstring: true
            members_order: source
            filters: ["!^_"]
            heading_level: 2
            show_signature_annotations: true
            separate_signature: true
            merge_init_into_class: true

markdown_extensions:
  - admonition
  - attr_list
  - tables
  - toc:
      permalink: true
  - pymdownx.superfences
  - pymdownx.highlight:
      anchor_linenums: false
  - pymdownx.details

validation:
  nav:
    omitted_files: warn
    not_found: warn
    absolute_links: warn
  links:
    not_found: warn
    anchors: warn
    absolute_links: warn
    unrecognized_links: warn

nav:
  - Home: index.md
  - Install: install.md
  - Tutorial: tutorial.md
  - User guide:
      - Datasets: datasets.md
      - Synthetic data: sim.md
      - Training and evaluation: training.md
      - Export and segment: export.md
      - Runtime and estimation: runtime.md
      - Flight recordings: bags.md
      - Campaigns: campaigns.md
      - The run folder and the report: run-folder.md
      - Formats and conventions: formats.md
      - Limits and errors: limits.md
      - Command reference: cli.md
  - How it was measured:
      - measured/index.md
      - Segmentation: measured/segmentation.md
      - Real photographs: measured/real-photographs.md
      - Estimation: measured/estimation.md
      - benchmarks/RESULTS.md: measured/results.md
  - API reference:
      - skysense.inference: api/inference.md
      - skysense.geometry: api/geometry.md
      - skysense.metrics: api/metrics.md
      - skysense.datasets: api/datasets.md
      - skysense.training: api/training.md
      - skysense.sim: api/sim.md
      - skysense.formats: api/formats.md
