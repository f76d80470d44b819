"""``python -m camproj``: the same as the ``camproj`` command."""

from camproj.cli import main

if __name__ == "__main__":
    raise SystemExit(main())
