"""One module per ``semsynth`` subcommand.

Each module defines ``register(subparsers)``, which adds its parser and sets
``func=run`` where ``run(args) -> int`` calls the matching Python API function.
``semsynth.cli.COMMANDS`` lists the modules in the order ``--help`` shows them.
"""
