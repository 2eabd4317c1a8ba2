site_name: sagabot
site_description: >-
  Evolving visually guided robot controllers (Cliff, Harvey & Husbands 1993) in MuJoCo, and
  running them on a GRBL gantry
docs_dir: docs
# `make docs` builds into site/ (ignored); the build test builds into a temporary folder.
site_dir: site
strict: true
exclude_docs: |
  /tools/
# The reference pages the code generates (the command line, the configuration keys).
hooks:
  - docs/tools/reference.py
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
  - attr_list
  - def_list
  - footnotes
  - tables
  - toc:
      permalink: true
  - pymdownx.details
  - pymdownx.highlight
  - pymdownx.inlinehilite
  - pymdownx.superfences
plugins:
  - search
  - mkdocstrings:
      default_handler: python
      handlers:
        python:
          options:
            docstring_style: google
            show_source: false
            show_root_heading: true
            show_root_full_path: true
            show_symbol_type_heading: true
            members_order: source
            filters: ["!^_"]
            heading_level: 2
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
  - Getting started: getting-started.md
  - Concepts:
      - The task: concepts/task.md
      - The model and the open values: concepts/model.md
      - The HAL: concepts/hal.md
      - The layers: concepts/layers.md
  - Guides:
      - Evolving: guides/evolving.md
      - A Ray cluster: guides/ray.md
      - Analysis: guides/analysis.md
      - The reproduction: guides/reproduction.md
      - Gymnasium: guides/gymnasium.md
      - The gantry: guides/gantry.md
      - The gantry backend inside: guides/gantry-internals.md
  - Reference:
      - Command line: reference/cli.md
      - Configuration: reference/config.md
      - API:
          - sagabot.hal: reference/api/hal.md
          - sagabot.model: reference/api/model.md
          - sagabot.evolution: reference/api/evolution.md
          - sagabot.gym: reference/api/gym.md
  - Results:
      - The reproduction: reproduce/results.md
      - Analysis of an evolved controller: results/analysis.md
      - Benchmarks: results/benchmarks.md
