"""The reproduction pipeline, by job: `grid` (the typed experiment grid, profiles and the
stages resolved from them), `run` (running those stages: make rules, sittings, the Ray
launcher, status and estimates), `analysis` (records to summary, claims, curves and
tables) and `publish` (notebooks, figures and tables, the report's inputs, the README)."""
