# The documentation site. With the docs extra's packages installed (`pip install '.[docs]'`, or
# the two packages it lists), `mkdocs build --strict -f docs/config/mkdocs.yml` writes site/
# (git-ignored) and `mkdocs serve -f docs/config/mkdocs.yml` previews it. The pages are
# docs/**/*.md; this folder holds only the configuration and its hooks (hooks.py): mkdocs wants
# its config file outside the pages' folder, and the repository's top level holds no more than
# the package's own files. .ci/docs builds the site in CI, warnings as errors. The Options page
# imports mpsflow (hooks.py reads the engine's option schema): build it where the package is
# installed, or with PYTHONPATH=python after building the extension.
site_name: mpsflow
site_description: Free-surface and non-Darcy porous-media flow with the Moving Particle Semi-implicit method
docs_dir: ..
site_dir: ../../site
exclude_docs: |
  /config/
  *.py
theme:
  name: mkdocs
markdown_extensions:
  - tables
  - toc:
      permalink: true
  - admonition
  - pymdownx.superfences
validation:
  omitted_files: warn
  absolute_links: warn
  unrecognized_links: warn
  anchors: warn
hooks:
  - hooks.py
plugins:
  - search
  - mkdocstrings:
      handlers:
        python:
          paths: [../../python]
          options:
            docstring_style: numpy
            show_source: false
            show_root_heading: true
            show_root_full_path: true
            heading_level: 2
            members_order: source
            merge_init_into_class: true
            show_signature_annotations: true
            separate_signature: true
            show_if_no_docstring: true
nav:
  - Home: index.md
  - Using mpsflow: usage.md
  - Examples: examples.md
  - Options: options.md
  - What the engine does: engine.md
  - Porous zones and media: porous.md
  - "Volume-conserving porous model: first attempt": porous/volume_model_attempt.md
  - "Lin (1998) dam break through crushed rock": porous/lin1998.md
  - Results:
      - The paper's seepage study: paper/index.md
      - Table 4: paper/table4.md
      - Validation: validation.md
      - Stability: stability/index.md
      - Stability runs: stability/stability.md
      - The tank at rest: stability/tank_instability.md
      - Accuracy against cost: study/index.md
      - Quick study, table: study/study.md
      - Quick study, orders: study/convergence.md
      - Full study, table: study/full/study.md
      - Full study, orders: study/full/convergence.md
      - Speed: bench/index.md
      - Beside MPS-Basic: bench/peers.md
      - Small scenes: bench/small.md
      - A million particles: bench/size.md
      - Engine benchmark: bench/engine.md
      - Scaling: bench/scaling.md
      - Two-level solver: bench/solver.md
      - The architecture change: bench/architecture_refactor.md
  - API reference: api.md
  - How it is built: architecture.md
  - Not yet: roadmap.md
