#!/usr/bin/env python3
"""Thin wrapper: the command lives in quad_studies.relaxed_hover (docs/rotor_loss.md's table)."""
import sys

from quad_studies.relaxed_hover import main

if __name__ == "__main__":
    sys.exit(main())
