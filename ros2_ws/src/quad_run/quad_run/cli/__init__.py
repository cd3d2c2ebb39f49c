"""The command of quad_run: quad-param-docs (scripts/param_docs.py)."""
