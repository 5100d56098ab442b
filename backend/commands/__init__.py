"""The ``axiswatch`` subcommands, one module each."""
