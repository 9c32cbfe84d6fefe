site_name: impedtool
site_description: Design requirements for force-interacting robot manipulators
docs_dir: docs
strict: true
theme:
  name: material
  features:
    - navigation.sections
    - content.code.copy
markdown_extensions:
  - tables
  - toc:
      permalink: true
  - admonition
  - pymdownx.superfences
hooks:
  - docs/hooks.py
nav:
  - Home: index.md
  - Spec files: spec.md
  - Commands:
      - derive: commands/derive.md
      - transient requirements: commands/responses.md
      - design: commands/design.md
      - stability: commands/stability.md
      - robot and workspace: commands/robot.md
      - verify: commands/verify.md
      - simulate and rank: commands/simulate.md
      - check: commands/check.md
      - export: commands/export.md
  - Check rules: rules.md
  - Corrections to the report: corrections.md
  - Performance: performance.md
  - Architecture: architecture.md
  - Changelog: changelog.md
exclude_docs: |
  hooks.py
