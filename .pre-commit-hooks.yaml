# pre-commit hook: the impedtool gate over spec files. In .pre-commit-config.yaml:
#   - repo: <this repository's git URL>
#     rev: <a commit SHA of it>   # `pre-commit autoupdate --freeze` pins one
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
  # One process for all the files: impedtool spreads its own work over the cores (check's
  # workers, the sampled boundaries), so pre-commit's parallel batches would oversubscribe them.
  require_serial: true
