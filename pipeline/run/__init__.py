"""Running the resolved stages: one stage, the make rules, the Ray launcher, sittings, the
recheck, status and estimates.

Standard library only at import (the Makefile runs modules of this package with the system
Python)."""
