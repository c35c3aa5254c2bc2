"""What readers see: the notebooks and their declared inputs, figure and table writers, the
report's inputs and checks, the README block.

Standard library only at import (the Makefile runs modules of this package with the system
Python)."""
