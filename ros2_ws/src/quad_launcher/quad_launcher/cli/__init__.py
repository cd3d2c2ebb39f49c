"""The launcher's commands (console scripts quad-launch, quad-compare; scripts/launch.py and
scripts/compare.py call them)."""


def launch() -> None:
    """The console script quad-launch: signal handlers in place before the launcher's imports load."""
    from quad_lockstep.early_signals import run
    run("quad_launcher.cli.launch", "launch.py")
