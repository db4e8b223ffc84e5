# pre-commit install: lint, format check and types before each commit (the same checks as .ci/run).
repos:
  - repo: local
    hooks:
      - id: ruff-check
        name: ruff check
        entry: ruff check src tests benchmarks experiments
        language: system
        pass_filenames: false
        types: [python]
      - id: ruff-format
        name: ruff format --check
        entry: ruff format --check src tests benchmarks experiments
        language: system
        pass_filenames: false
        types: [python]
      - id: mypy
        name: mypy
        entry: mypy src/elevnav
        language: system
        pass_filenames: false
        types: [python]
