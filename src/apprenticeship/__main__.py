"""``python -m apprenticeship``: the same as the ``apprenticeship`` command."""

from __future__ import annotations

from apprenticeship.cli.parser import main

if __name__ == "__main__":
    raise SystemExit(main())
