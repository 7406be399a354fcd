# the same checks CI runs (.ci/run): `pip install pre-commit && pre-commit install`
repos:
  - repo: local
    hooks:
      - id: ruff
        name: ruff
        entry: ruff check
        language: system
        types: [python]
      - id: mypy
        name: mypy (the library)
        entry: mypy
        language: system
        pass_filenames: false
        types: [python]
