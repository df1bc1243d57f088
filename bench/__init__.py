"""Benchmarks: each module's ``run()`` returns rows measured against a peer or reference in the same run."""

import grasp_nodes  # noqa: F401  (first, before numpy: the benchmarks run with the BLAS threads a user's command gets)
