"""The reproduction pipeline: profiles, aggregation of run results, claims and checks."""
