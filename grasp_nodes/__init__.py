"""grasp_nodes: a task-level grasp planner for the Salisbury hand on a Puma 560 (Pollard 1989)."""

import os
import sys

# One BLAS thread per process, unless the user says otherwise.  The planner's matrix
# products are small: on a 2-core machine a second OpenBLAS thread gave the same wall time
# for a whole plan (0.27-2.9 s on five scenes) while it spun for 10-28 % more CPU on meshes,
# CPU that the other node processes, or a second evaluation worker, then lack.  It must be
# set before numpy is first imported; a program that imported numpy already keeps its own.
if "numpy" not in sys.modules:
    os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")
