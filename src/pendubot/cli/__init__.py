"""Layer 7: the command-line tool ``pendubot`` (argument parsing and error messages only).

The entry point is :func:`pendubot.cli.main.main` (``from pendubot.cli.main import main``);
this package deliberately does not re-export it, so that ``pendubot.cli.main`` stays the module.
"""

__all__: list[str] = []
