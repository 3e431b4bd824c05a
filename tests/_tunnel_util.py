"""What the light tunnel's tests count again on their own (tests/placement/test_tunnel.py and
tests/freecad/test_tunnel_workbench.py)."""
import numpy as np


def in_tube_area(rigs, P, R):
    """Whether the ray P + s R (s > 0) meets a rig's tube area from its lit side: the rectangle
    of its tubes' length by its rows +- half a pitch (scene-format rigs, one tube per row)."""
    for r in rigs:
        o = np.array(r["frame"]["origin"])
        a = np.array(r["frame"]["axis"])
        c = np.array(r["frame"]["across"])
        n = np.cross(a, c)
        toward, height = R @ n, (P - o) @ n
        if not (toward < 0 and height > 0):
            continue
        X = P + (height / -toward) * R - o
        x, y = X @ a, X @ c
        p = r["row_pitch"]
        length = r["tubes_per_row"] * r["tube_length"] + (r["tubes_per_row"] - 1) * r.get(
            "tube_gap", 0.0)
        if 0 <= x <= length and -p / 2 <= y <= (r["rows"] - 1) * p + p / 2:
            return True
    return False
