"""The studies' commands (console scripts quad-sweep, quad-tune; scripts/sweep.py and
scripts/tune.py call them)."""
