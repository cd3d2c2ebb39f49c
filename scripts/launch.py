#!/usr/bin/env python3
"""Thin wrapper: the command lives in quad_launcher.cli.launch (also installed as the console script
quad-launch); its signal handlers are in place before the command's imports load."""
from quad_launcher.cli import launch

if __name__ == "__main__":
    launch()
