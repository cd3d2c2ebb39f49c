#!/usr/bin/env python3
"""Thin wrapper: the command lives in quad_offline.cli.analyze (also installed as a console script)."""
import sys

from quad_offline.cli.analyze import main

if __name__ == "__main__":
    sys.exit(main())
