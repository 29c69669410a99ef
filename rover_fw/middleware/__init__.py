"""Correlation middlewares: tile embeddings -> score grids.

``prompts`` (the YAML prompt system), ``contrast`` (navigability and target by
positive/negative contrast), ``familiarity`` (the decaying memory of places),
``base`` (the ``Embedded`` frame they all consume). docs/perception.md has the
formulas.
"""
