"""Batch macro: render several CAD files under the same lamp rig with the CylinderLight macro API.

    .venv/bin/python examples/batch_macro.py -o build/batch  part1.step part2.brep design.FCStd
    freecadcmd examples/batch_macro.py part1.step part2.brep      (writes ./cylinderlight_batch/)

For each file: the shapes (an .FCStd brings its own Study and rigs), black car paint, a rig fitted
above the part unless the document has one, a camera fitted to the part; writes <name>.exr (every
channel), <name>.png and <name>.json (report), and prints one line of numbers per file.
freecadcmd opens the files it is given as documents too; the macro reads them itself either way.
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


def render_files(paths, out_dir, width=480, height=360):
    os.makedirs(out_dir, exist_ok=True)
    settings = {"width": width, "height": height, "antialias": 2, "material": "Black car paint"}
    rows = []
    for path in paths:
        name = os.path.splitext(os.path.basename(path))[0]
        result = cl.render(path, settings=settings)
        exr = result.save(os.path.join(out_dir, name + ".exr"))
        lux = result.channels["illuminance.Y"]
        lux = lux[np.isfinite(lux) & (result.channels["patch.id"] >= 0)]
        rows.append((name, result.report["time_s"]["total"], float(lux.mean()), exr))
        print(f"{name}: {result.report['time_s']['total']:.2f} s, "
              f"{result.report['counts']['patches']} patches, mean {lux.mean():.0f} lx "
              f"(min {lux.min():.0f}, max {lux.max():.0f}) -> {exr}", flush=True)
    return rows


def main(argv):
    p = argparse.ArgumentParser(description="Render CAD files under a lamp rig (CylinderLight)")
    p.add_argument("files", nargs="+", help=".step, .iges, .brep or .FCStd files")
    p.add_argument("-o", "--output", default=os.environ.get("CYLINDERLIGHT_OUT",
                                                            "cylinderlight_batch"))
    p.add_argument("--width", type=int, default=480)
    p.add_argument("--height", type=int, default=360)
    args = p.parse_args(argv)
    render_files(args.files, args.output, args.width, args.height)


if __name__ in ("__main__", "batch_macro"):  # freecadcmd runs a macro under its file's name
    main(sys.argv[1:])
