"""The experiment grid: its typed rows and kinds, the profiles, and every stage resolved from
them.

Standard library only at import (the Makefile runs modules of this package with the system
Python)."""
