#!/usr/bin/env python3
"""Thin wrapper: the command lives in quad_studies.learning (docs/learning.md's tables)."""
import sys

from quad_studies.learning import main

if __name__ == "__main__":
    sys.exit(main())
