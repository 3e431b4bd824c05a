"""Batch macro: render several CAD files, each from several views, with the CylinderLight macro API.

    .venv/bin/python examples/batch_macro.py -o build/batch part1.step part2.brep design.FCStd
    .venv/bin/python examples/batch_macro.py -o build/batch --views iso front top 1,-1,0.3 \\
        --lighting rigs.json --width 640 --height 480 --antialias 2 --shadows part.step
    freecadcmd examples/batch_macro.py part1.step part2.brep      (writes ./cylinderlight_batch/)

For each file and view: the shapes (an .FCStd brings its own Study, its lamps and its camera unless
--views is given), black car paint, the lighting (default: a light tunnel fitted to each view, so
that the stripes cover the part; or a rig file: a scene file's lamps, a JSON list of rigs or one
rig), a camera fitted to the part from the view (a name, or a direction x,y,z from the part toward
the eye); writes <name>_<view>.exr (every channel), .png and .json (report), and prints one line of
numbers per render: time, patches, the share of the part the stripes' tunnel covers, mean lux.
Shadows are off unless --shadows is given (the stripes in seconds; with a tunnel around the part
the shadows take minutes). freecadcmd opens the files it is given as documents too; the macro reads
them itself either way.
"""
import argparse
import importlib.util
import os
import sys

if importlib.util.find_spec("FreeCAD") is None:  # a plain Python: FreeCAD's modules (Debian path)
    sys.path.append("/usr/lib/freecad-python3/lib")
sys.path.insert(0, os.path.dirname(os.path.dirname(os.path.abspath(__file__))))

import numpy as np  # noqa: E402

import freecad_cylinderlight as cl  # noqa: E402


def parse_view(text):
    """A view name (iso, front, top, ...) or a direction "x,y,z"."""
    if "," in text:
        return [float(c) for c in text.split(",")]
    return text


def render_files(paths, out_dir, width=480, height=360, views=("iso",), lighting="tunnel",
                 antialias=2, shadows=False):
    os.makedirs(out_dir, exist_ok=True)
    settings = {"width": width, "height": height, "antialias": antialias, "shadows": shadows,
                "material": "Black car paint"}
    rows = []
    for path in paths:
        name = os.path.splitext(os.path.basename(path))[0]
        for view in views:
            tag = view if isinstance(view, str) else "dir_" + "_".join(f"{c:g}" for c in view)
            result = cl.render(path, rig=lighting, camera=view, settings=settings)
            exr = result.save(os.path.join(out_dir, f"{name}_{tag}.exr"))
            lux = result.channels["illuminance.Y"]
            lux = lux[np.isfinite(lux) & (result.channels["patch.id"] >= 0)]
            cover = result.report.get("coverage")
            rows.append((name, tag, result.report["time_s"]["total"], cover, float(lux.mean()),
                         exr))
            print(f"{name} {tag}: {result.report['time_s']['total']:.2f} s, "
                  f"{result.report['counts']['patches']} patches, "
                  + (f"stripes' tunnel covers {100 * cover:.1f} %, " if cover is not None
                     else "") +
                  f"mean {lux.mean():.0f} lx (min {lux.min():.0f}, max {lux.max():.0f}) -> {exr}",
                  flush=True)
    return rows


def main(argv):
    p = argparse.ArgumentParser(description="Render CAD files under a light tunnel or lamp rigs "
                                "(CylinderLight)")
    p.add_argument("files", nargs="+", help=".step, .iges, .brep or .FCStd files")
    p.add_argument("-o", "--output", default=os.environ.get("CYLINDERLIGHT_OUT",
                                                            "cylinderlight_batch"))
    p.add_argument("--views", nargs="+", type=parse_view, default=["iso"],
                   help="iso, front, back, left, right, top, bottom or x,y,z (toward the eye)")
    p.add_argument("--lighting", default="tunnel",
                   help="'tunnel' (fitted to each view) or a rig file (JSON)")
    p.add_argument("--width", type=int, default=480)
    p.add_argument("--height", type=int, default=360)
    p.add_argument("--antialias", type=int, default=2)
    p.add_argument("--shadows", action="store_true")
    args = p.parse_args(argv)
    render_files(args.files, args.output, args.width, args.height, args.views, args.lighting,
                 args.antialias, args.shadows)


if __name__ in ("__main__", "batch_macro"):  # freecadcmd runs a macro under its file's name
    main(sys.argv[1:])
