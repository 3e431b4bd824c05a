"""The entry points whose workers share state (cl_shade's first error, its statistics, the
progress counts; cl_point_light_visible's), on two threads with errors in several of them; run by
test_sanitize.py under the ThreadSanitizer build. Exits 0 when they returned as documented (a data
race is reported by ThreadSanitizer on stderr)."""
import numpy as np

import _clib_calls
from cylinderlight import _clib, shadows


def main():
    cs, rig = _clib_calls.slats_scene(), _clib_calls.rig_struct()
    for _ in range(3):  # every point fails on both threads: one message, the first
        (rc, msg), _ = _clib_calls.shade(cs, rig, 600, 2)
        assert rc == _clib.CL_ERR_LIMIT and msg.startswith("point "), (rc, msg)
    P = np.zeros((600, 3))
    P[:, 0] = np.linspace(-0.2, 0.2, 600)
    N = np.tile([0.0, 0.0, 1.0], (600, 1))
    seen = shadows.point_light_visible(cs, P, N, [0.0, 0.0, 2.0], threads=2)
    assert np.all((seen >= 0) & (seen <= 1))
    cs.close()
    print("tsan driver: all calls returned as documented")


if __name__ == "__main__":
    main()
