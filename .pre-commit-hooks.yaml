# pre-commit hook: the impedtool gate over spec files. In .pre-commit-config.yaml:
#   - repo: <this repository>
#     rev: <tag>
#     hooks:
#       - id: impedtool-check
#         files: ^specs/     # where your specs live
- id: impedtool-check
  name: impedtool check
  description: Check impedance spec files (force limits, jamming, stability margins, evidence).
  entry: impedtool check
  language: python
  types: [yaml]
  files: ^specs/
