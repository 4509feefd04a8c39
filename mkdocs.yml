# The documentation site: `make docs` (mkdocs build --strict: every warning is an error).
site_name: adrc-mj
site_description: A MuJoCo-backed test-bed for linear ADRC in output and error form
repo_name: adrc-mj
docs_dir: docs
exclude_docs: hooks.py
strict: true
theme:
  name: material
  features:
    - navigation.sections
    - content.code.copy
nav:
  - Home: index.md
  - Getting started: getting-started.md
  - Command line: cli.md
  - API reference:
      - Package: api/package.md
      - Design and controllers: api/controllers.md
      - Closed loop and tables: api/simulate.md
      - Transfer functions and analysis: api/analysis.md
      - Signals and plants: api/signals.md
      - Tuning assistant: api/assistant.md
      - Compare: api/compare.md
      - Sweeps: api/sweep.md
      - Recording: api/recording.md
hooks:
  - docs/hooks.py
markdown_extensions:
  - admonition
  - tables
  - toc:
      permalink: true
      # GitHub's anchors, so that the README's links work on the site too
      slugify: !!python/object/apply:pymdownx.slugs.slugify {kwds: {case: lower}}
  - pymdownx.highlight
  - pymdownx.superfences
  - pymdownx.snippets:
      base_path: ["."]
      check_paths: true
plugins:
  - search
  - mkdocstrings:
      default_handler: python
      handlers:
        python:
          paths: ["."]
          options:
            docstring_style: numpy
            show_source: false
            show_root_heading: true
            members_order: source
            show_signature_annotations: true
            separate_signature: true
            filters: ["!^_"]
validation:
  omitted_files: warn
  absolute_links: warn
  unrecognized_links: warn
  anchors: info
