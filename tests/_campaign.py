"""How long the hostile-input campaign runs: short in `make test`, long in `make fuzz`, which sets
CYLINDERLIGHT_FUZZ=N (N times the examples of the property tests, drawn anew on every run, and N
times the Ctrl-C and SIGKILL repetitions)."""
import os

SCALE = max(1, int(os.environ.get("CYLINDERLIGHT_FUZZ", "1") or 1))
LONG = SCALE > 1
# hypothesis: the same examples on every short run (CI stays reproducible), new ones in a long run;
# no example database in the tree
HYPOTHESIS = {"deadline": None, "derandomize": not LONG, "database": None}


def times(n):
    return n * SCALE
