"""From run records to results: aggregation, statistics, the summary, claims and their checks,
curves and tables.

Standard library only at import (the Makefile runs modules of this package with the system
Python)."""
