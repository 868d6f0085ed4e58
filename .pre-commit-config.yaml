# pip install pre-commit && pre-commit install: ruff lints and formats each commit, as
# .ci/run checks. The ruff version matches the one pinned in the test extra.
repos:
  - repo: https://github.com/astral-sh/ruff-pre-commit
    rev: v0.17.7
    hooks:
      - id: ruff
        args: [--fix]
      - id: ruff-format
  - repo: https://github.com/pre-commit/pre-commit-hooks
    rev: v5.0.0
    hooks:
      - id: end-of-file-fixer
        exclude: ^(benchmarks/results/|pbga_torch/data/)
      - id: trailing-whitespace
        exclude: ^(benchmarks/results/|pbga_torch/data/)
      - id: check-yaml
