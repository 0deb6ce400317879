# The documentation site: pip install -e ".[docs]" && mkdocs serve (CI: mkdocs build --strict, .ci/run).
site_name: ultra-spine-env
site_description: MuJoCo simulation, statics and Gymnasium environments of the ULTRA Spine tensegrity robot
docs_dir: docs
site_dir: site
exclude_docs: |
  hooks.py

theme:
  name: material
  features:
    - navigation.sections
    - navigation.top
    - navigation.indexes
    - search.suggest
    - search.highlight
    - content.code.copy
    - toc.follow

# The tables that are the code's (config keys, info keys, reward terms, hyperparameters, commands) are generated
# when the site is built: docs/hooks.py replaces each page's `<!-- generate: ... -->` marker.
hooks:
  - docs/hooks.py

plugins:
  - search
  - mkdocstrings:
      handlers:
        python:
          options:
            docstring_style: google
            # The project's Args: sections name several parameters on one line ("env_id, env_kwargs: ..."), which
            # griffe would take for one unknown parameter; and types live in the signatures, not the docstrings.
            docstring_options:
              warn_unknown_params: false
              warn_missing_types: false
            show_if_no_docstring: true  # every public function and class, documented or not
            show_root_heading: true
            show_root_full_path: true
            show_source: false
            members_order: source
            merge_init_into_class: true
            separate_signature: true
            show_signature_annotations: true
            signature_crossrefs: true
            show_symbol_type_heading: true
            show_symbol_type_toc: true
            summary: true
            heading_level: 2
            filters: ["!^_"]  # public names only (a class's __init__ is merged into it)

markdown_extensions:
  - admonition
  - attr_list
  - tables
  - toc:
      permalink: true
  - pymdownx.highlight
  - pymdownx.superfences

# Unresolved links and anchors are warnings, which --strict makes errors (external links are not checked).
validation:
  omitted_files: warn
  absolute_links: warn
  unrecognized_links: warn
  anchors: warn

nav:
  - Home: index.md
  - Getting started: getting-started.md
  - Guide:
      - Environments: environments.md
      - Training: training.md
      - Sweeps: sweeps.md
      - Evaluation and recordings: evaluation.md
      - Datasets: datasets.md
      - Faults: faults.md
      - A robot on the bench: lab.md
      - Benchmarks: benchmarks.md
  - Design:
      - The robot and the model: design.md
      - Architecture: architecture.md
      - The paper: paper.md
      - Versions: versions.md
      - The design study: design-study.md
  - Results:
      - results/index.md
      - Learning from scratch: results/from-scratch.md
      - Longer runs and the plateau: results/plateau.md
      - Precision: results/precision.md
      - The default config: results/default-config.md
      - Identifying the hardware: results/distillation.md
      - The baselines: results/controllers.md
      - Benchmarks: results/benchmarks.md
      - The accuracy study: results/accuracy.md
      - The shipped policies' tables: images/pretrained.md
  - API reference:
      - reference/index.md
      - Environments: reference/envs.md
      - Env config: reference/env-config.md
      - Spine config: reference/spine-config.md
      - Layouts: reference/layout.md
      - Tasks: reference/tasks.md
      - The step: reference/step.md
      - Simulation: reference/simulation.md
      - Training config: reference/train-config.md
      - Controllers: reference/controllers.md
      - Training: reference/training.md
      - Evaluation: reference/evaluation.md
      - Paper: reference/paper.md
      - Design study: reference/design.md
      - Identification: reference/identify.md
      - Benchmarks: reference/benchmarks.md
      - Command line: reference/cli.md
      - Errors and exit statuses: reference/errors.md
  - Glossary: glossary.md
