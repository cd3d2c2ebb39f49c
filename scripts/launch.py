#!/usr/bin/env python3
"""Thin wrapper: the command lives in quad_run.cli.launch (also installed as a console script)."""
import sys

from quad_msgs_py.early_signals import install

install("launch.py")  # before the imports of the command: Ctrl-C during them is one line too

from quad_run.cli.launch import main  # noqa: E402

if __name__ == "__main__":
    sys.exit(main())
