site_name: auvtrack
site_description: >-
  Discrete-time AUV trajectory tracking: online quintic planning, computed torque and GESO
  disturbance rejection, a tested implementation of the paper.
docs_dir: docs
strict: true
theme:
  name: readthedocs
  navigation_depth: 3

extra_css:
  - css/extra.css

nav:
  - Home: index.md
  - Architecture: architecture.md
  - Paper equations → code: equations.md
  - The design on a continuous plant: continuous-plant.md
  - 'Planning: limits and options': planning.md
  - BlueROV2 Heavy: bluerov2.md
  - 'REMUS 100: a torpedo AUV': remus100.md
  - Which controller?: which-controller.md
  - Navigation: navigation.md
  - Live missions: live.md
  - Reinforcement learning: gym.md
  - Command line: cli.md
  - Contributing: contributing.md
  - API reference:
      - Model and plants: api/model.md
      - Planning: api/planning.md
      - Controller and observer: api/controller.md
      - Simulation and studies: api/simulation.md
      - Navigation: api/navigation.md
      - Live missions: api/live.md
      - Reinforcement learning: api/gym.md
      - Results, I/O and errors: api/results.md
      - Command-line modules: api/cli.md

# docs/hooks/ holds build code, not pages
exclude_docs: |
  hooks/

hooks:
  - docs/hooks/cli_help.py
  - docs/hooks/registries.py

markdown_extensions:
  - toc:
      permalink: true
  - admonition
  - tables
  - fenced_code

plugins:
  - search
  - mkdocstrings:
      default_handler: python
      handlers:
        python:
          paths: [src]
          options:
            extensions:
              - docs/hooks/griffe_markdown.py:PlainTextDocstrings
            docstring_style: numpy
            show_source: false
            show_root_heading: true
            show_root_full_path: true
            heading_level: 2
            members_order: source
            filters: ["!^_"]
            show_signature_annotations: false
            separate_signature: true
            merge_init_into_class: true
            show_if_no_docstring: true

validation:
  omitted_files: warn
  absolute_links: warn
  unrecognized_links: warn
  anchors: warn
