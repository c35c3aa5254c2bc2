"""Shared infrastructure: atomic writes, JSON lines, CLI conventions, seed lists, result paths,
machine provenance. Imports neither the task (env) nor any learner."""
