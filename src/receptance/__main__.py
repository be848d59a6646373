"""``python -m receptance``: the same command line as the ``receptance`` script."""

from receptance.cli import main

if __name__ == "__main__":  # pragma: no cover - run as a module
    main()
