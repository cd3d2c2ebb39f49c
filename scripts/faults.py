#!/usr/bin/env python3
"""Thin wrapper: the command lives in quad_faults.campaign (also installed as a console script)."""
import sys

from quad_faults.campaign import main

if __name__ == "__main__":
    sys.exit(main())
