#!/usr/bin/env python3
"""Thin wrapper: the command lives in quad_studies.cli.sweep (also installed as a console script)."""
import sys

from quad_studies.cli.sweep import main

if __name__ == "__main__":
    sys.exit(main())
