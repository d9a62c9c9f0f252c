site_name: walker
site_description: DCM/LQG biped walking (Kasaei, Lau, Pereira, IROS 2019) on a full-body MuJoCo humanoid
repo_url: https://github.com/walker-locomotion/walker
docs_dir: docs
exclude_docs: |
  hooks.py
site_dir: site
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
extra_javascript:
  - js/mathjax.js
  - https://unpkg.com/mathjax@3/es5/tex-mml-chtml.js
hooks:
  - docs/hooks.py
plugins:
  - search
  - mkdocstrings:
      handlers:
        python:
          options:
            show_source: false
            docstring_style: google
            members_order: source
nav:
  - Home: index.md
  - Using walker:
      - Commands: cli.md
      - Scenario fields: scenario-reference.md
      - Outputs: outputs.md
      - Live viewer and Rerun: viewer.md
      - Your own robot: robots.md
      - Python API: api.md
  - How it works:
      - The method: method.md
      - The full-body stabilizer: stabilizer.md
      - Step adjustment and timing: step-adjustment.md
      - Turning and footstep lists: turning.md
      - The gait envelope and its refusals: envelope.md
  - Results:
      - Push searches and maps: pushes.md
      - Case studies: analyses.md
      - Speed: speed.md
  - Development: development.md
validation:
  omitted_files: warn
  absolute_links: warn
  unrecognized_links: warn
  anchors: warn
