"""The images of two checkouts compared channel by channel: each shared scene rendered by this
checkout and by another one (its Python and its build, in a process of its own), every channel's
largest difference and whether the two are the same bitwise, the reports' coherence counts and
shading stats too. For a change meant to leave the images as they were (issue 23: bitwise, or
explained and within 1e-6).

    .venv/bin/python bench/compare_renders.py OTHER_CHECKOUT [--width W --height H]
        [--no-shadows] [scene.json ...]

Writes build/bench/render_identity.json."""
import argparse
import os
import subprocess
import sys
import tempfile

import numpy as np

import _bench

DEFAULT = [os.path.join(_bench.SCENES, n)
           for n in ("teapot_rows.json", "office.json", "shell1_lamps.json")]

CHILD = """
import sys
sys.path[:0] = [{core!r}, {root!r}]
import numpy as np
from cylinderlight.render import render
from cylinderlight.scene import load_scene
out = {{}}
for path in {scenes!r}:
    r = render(load_scene(path), **{kw!r})
    for k, v in r.channels.items():
        out[path + "|" + k] = v
    out[path + "|#counts"] = np.array(repr((r.report["coherence"], r.report["shading_stats"])))
np.savez({out!r}, **out)
"""


def images(checkout, scenes, kw, out):
    """Render the scenes with the checkout's Python and build into the npz file out."""
    env = dict(os.environ, CYLINDERLIGHT_LIB=os.path.join(checkout, "core", "cylinderlight",
                                                          "lib", "libcylinderlight.so"))
    code = CHILD.format(core=os.path.join(checkout, "core"), root=checkout, scenes=scenes, kw=kw,
                        out=out)
    subprocess.run([sys.executable, "-c", code], env=env, check=True)
    return np.load(out)


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("other")
    ap.add_argument("scenes", nargs="*", default=DEFAULT)
    ap.add_argument("--width", type=int)
    ap.add_argument("--height", type=int)
    ap.add_argument("--no-shadows", action="store_true")
    ap.add_argument("--output", default=os.path.join(_bench.OUT_DIR, "render_identity.json"))
    args = ap.parse_args()
    kw = {k: v for k, v in (("width", args.width), ("height", args.height),
                            ("shadows", False if args.no_shadows else None)) if v is not None}
    scenes = [os.path.abspath(p) for p in args.scenes]
    with tempfile.TemporaryDirectory() as tmp:
        a = images(_bench.ROOT, scenes, kw, os.path.join(tmp, "this.npz"))
        b = images(os.path.abspath(args.other), scenes, kw, os.path.join(tmp, "other.npz"))
        rows = []
        for key in a.files:
            path, channel = key.split("|")
            x, y = a[key], b[key]
            if channel == "#counts":
                same, worst = str(x) == str(y), None
            else:
                x, y = x.astype(np.float64), y.astype(np.float64)
                same = bool(np.array_equal(x, y, equal_nan=True))
                both = np.isfinite(x) & np.isfinite(y)
                worst = {"abs": float(np.abs(x[both] - y[both]).max()) if both.any() else 0.0,
                         "finite_differ": int((np.isfinite(x) != np.isfinite(y)).sum())}
            rows.append({"scene": os.path.basename(path), "channel": channel, "bitwise": same,
                         "max_difference": worst})
            if not same:
                print(f"{os.path.basename(path):<18} {channel:<16} differs: {worst}")
    print(f"{sum(r['bitwise'] for r in rows)} of {len(rows)} channels and reports the same "
          f"bitwise ({kw or 'the scenes own settings'})")
    _bench.write_json(args.output, {"settings": kw, "other": os.path.abspath(args.other),
                                    "channels": rows})


if __name__ == "__main__":
    main()
