"""Orchestration: the CLI, compose runner, record/replay, training, evaluation and benchmarks."""
