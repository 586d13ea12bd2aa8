"""The ``pymunkbed`` command (and ``python -m pymunkbed``). Only this small module
loads before the command can catch a Ctrl-C: pressed while numpy, matplotlib and
the engines load, it is one line, not a traceback."""

import sys


def main():
    try:
        from .cli import main as cli
    except KeyboardInterrupt:
        sys.stderr.write("Interrupted.\n")
        sys.exit(130)
    return cli()


if __name__ == "__main__":
    main()
