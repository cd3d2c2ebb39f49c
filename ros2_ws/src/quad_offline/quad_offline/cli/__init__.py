"""The offline runner's commands (console scripts quad-simulate, quad-analyze; scripts/simulate.py
and scripts/analyze.py call them)."""
