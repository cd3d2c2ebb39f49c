#!/usr/bin/env python3
"""Thin wrapper: the command lives in quad_launcher.cli.compare (also installed as a console script)."""
import sys

from quad_launcher.cli.compare import main

if __name__ == "__main__":
    sys.exit(main())
