"""The commands (console scripts quad-launch, quad-simulate, ...; scripts/*.py call them)."""


def launch() -> None:
    """The console script quad-launch: signal handlers in place before the launcher's imports load."""
    from quad_lockstep.early_signals import run
    run("quad_run.cli.launch", "launch.py")
