"""Benchmarks: each module's ``run()`` returns rows measured against a peer or reference in the same run."""
