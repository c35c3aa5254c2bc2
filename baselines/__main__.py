"""`python -m baselines ...`: see baselines/cli.py."""

from baselines.cli import main

if __name__ == "__main__":
    raise SystemExit(main())
