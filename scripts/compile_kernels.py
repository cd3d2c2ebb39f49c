#!/usr/bin/env python3
"""Thin wrapper: the command lives in quad_launcher.cli.compile_kernels."""
import sys

from quad_launcher.cli.compile_kernels import main

if __name__ == "__main__":
    sys.exit(main())
