"""Benchmarks and experiments; each module here is one `gesturebot bench NAME`."""
