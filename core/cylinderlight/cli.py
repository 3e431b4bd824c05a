"""The command line: ``cylinderlight render | grid | convert | place``.

Exit status 0 on success; otherwise one line ``cylinderlight: error: ...`` naming the problem on
stderr and status 2 (bad input) or 130 (interrupted). Progress goes to stderr once a stage has run
for a second.
"""
import argparse
import os
import sys
import time

from . import imageio
from ._clib import Cancelled, CLibError
from .progress import time_left
from .scene import SceneError, load_scene


class Progress:
    """Shows `stage NN%` on stderr once a stage has run for a second, and the time it still needs
    once that can be told (time_left): rewritten in place on a terminal, a line every 5 seconds
    in a log."""

    def __init__(self, stream=sys.stderr, clock=time.monotonic):
        self.stream, self.clock = stream, clock
        self.tty = stream.isatty()
        self.last = 0.0
        self.stage = None

    def __call__(self, stage, done, total):
        now = self.clock()
        if stage != self.stage:
            self.stage, self.stage_start = stage, now
        if now - self.stage_start < 1.0 or now - self.last < (0.2 if self.tty else 5.0) or \
                total <= 0:
            return
        self.last = now
        end = "\r" if self.tty else "\n"
        left = time_left(now - self.stage_start, done / total)
        eta = f", about {left:.0f} s left" if left is not None else ""
        self.stream.write(f"cylinderlight: {stage} {100.0 * done / total:5.1f}%{eta}   {end}")
        self.stream.flush()


def _render(args):
    from .render import render

    scene = load_scene(args.scene)
    res = render(scene, width=args.width, height=args.height, tolerance=args.tolerance,
                 antialias=args.antialias, coherence_cell=args.coherence_cell,
                 shadows=False if args.no_shadows else None, on_progress=Progress())
    res.save(args.output, args.png, args.report)
    for w in scene.warnings:
        print(f"cylinderlight: warning: {w}", file=sys.stderr)
    t = res.report["time_s"]["total"]
    print(f"wrote {os.path.abspath(args.output)}" + (
        f" and {os.path.abspath(args.png)}" if args.png else "") + f" ({t:.2f} s)")


def _grid(args):
    from .render import grid_illuminance

    scene = load_scene(args.scene)
    if not scene.grids:
        raise SceneError(f"{os.path.basename(args.scene)}: grids: the scene has no grid")
    if args.tolerance:
        scene.render["tolerance"] = args.tolerance
    out = grid_illuminance(scene, on_progress=lambda d, t: Progress()("grid", d, t))
    imageio.write_json(args.output, out)
    if args.png:
        from .illuminance import false_colour_png

        base, ext = os.path.splitext(args.png)
        for g in out["grids"]:
            path = args.png if len(out["grids"]) == 1 else f"{base}_{g['name']}{ext}"
            false_colour_png(g["lux"], path, title=g["name"])
            print(f"wrote {os.path.abspath(path)}")
    for g in out["grids"]:
        print(f"{g['name']}: average {g['average']:.1f} lx, min {g['min']:.1f}, "
              f"max {g['max']:.1f}, uniformity {g['uniformity']:.3f}")
    print(f"wrote {os.path.abspath(args.output)}")


def _convert(args):
    try:
        from freecad_cylinderlight.convert import convert_file, patchset_to_json
    except ImportError as e:
        raise SceneError(f"convert needs FreeCAD ({e})")
    if not os.path.isfile(args.model):
        raise SceneError(f"model file not found: {args.model}")
    ps, warnings = convert_file(args.model, faces=args.faces)
    for w in warnings:
        print(f"cylinderlight: warning: {w}", file=sys.stderr)
    imageio.write_json(args.output, patchset_to_json(ps))
    print(f"wrote {ps.n} patches to {os.path.abspath(args.output)}")


def _place(args):
    from .placement import place_command

    place_command(args)


def _seams(args):
    from .seams import seams_command

    seams_command(args)


def parser():
    p = argparse.ArgumentParser(prog="cylinderlight", description=(
        "Shade rational Bezier patches under rows of cylindrical lamps (Nishita, Takita, "
        "Nakamae) and measure illuminance."))
    sub = p.add_subparsers(dest="command", required=True)
    r = sub.add_parser("render", help="render a scene to an EXR (and PNG)")
    r.add_argument("scene")
    r.add_argument("-o", "--output", required=True, help="EXR file to write")
    r.add_argument("--png", help="tone-mapped PNG to write")
    r.add_argument("--width", type=int)
    r.add_argument("--height", type=int)
    r.add_argument("--antialias", type=int)
    r.add_argument("--tolerance", type=float)
    r.add_argument("--coherence-cell", type=int,
                   help="largest cell of samples interpolated (1: shade every sample exactly)")
    r.add_argument("--no-shadows", action="store_true",
                   help="leave out the shadow stage (the stripes in seconds: most of a full "
                        "render's time is its shadows)")
    r.add_argument("--report", help="JSON report to write")
    r.set_defaults(fn=_render)
    g = sub.add_parser("grid", help="illuminance on the scene's grids (lux)")
    g.add_argument("scene")
    g.add_argument("-o", "--output", required=True)
    g.add_argument("--png", help="false-colour picture of the grid(s) with a lux legend")
    g.add_argument("--tolerance", type=float)
    g.set_defaults(fn=_grid)
    c = sub.add_parser("convert", help="the exact rational Bezier patches of a CAD model")
    c.add_argument("model")
    c.add_argument("-o", "--output", required=True)
    c.add_argument("--faces", type=int, nargs="*", help="0-based face indices")
    c.set_defaults(fn=_convert)
    pl = sub.add_parser("place", help="propose lamp rigs by counting reflected rays")
    pl.add_argument("scene")
    pl.add_argument("-o", "--output", required=True, help="scene file with the proposed rigs")
    pl.add_argument("--hitmap", help="PNG of the hit counts on the reference plane")
    pl.add_argument("--plane", help="reference plane: ceiling[:Z], wall[:D] or px,py,pz,nx,ny,nz "
                    "(scene units; default: a ceiling at the first rig's height)")
    pl.add_argument("--cell", type=float, help="grid cell size on the plane (scene units)")
    pl.add_argument("--coverage", type=float, help="share of the rays the rigs should catch")
    pl.add_argument("--threshold", type=int, help="hits per cell that call for a lamp")
    pl.add_argument("--orientation", help="tube direction: major, minor, template or degrees")
    pl.add_argument("--patches", type=int, nargs="*", help="only these patches' reflections")
    pl.add_argument("--objects", nargs="*", help="only these objects (names or indices)")
    pl.add_argument("--pixels", type=float, nargs=4, metavar=("X0", "Y0", "X1", "Y1"),
                    help="only this pixel rectangle (where must the rig be to light it?)")
    pl.add_argument("--width", type=int)
    pl.add_argument("--height", type=int)
    pl.add_argument("--add", action="store_true",
                    help="add the proposed rigs to the scene's lamps instead of replacing them")
    pl.add_argument("--fit", choices=["tunnel"],
                    help="fit a light tunnel to the view (tunnel.py) instead of counting rays on "
                         "one plane: the scene's own tunnel entry, or the defaults")
    pl.add_argument("--stripes", type=int, help="with --fit tunnel: tubes across the part")
    pl.add_argument("--direction", type=float,
                    help="with --fit tunnel: the tubes' direction in degrees from the camera's "
                         "right toward its up (default: across the seams or the long axis)")
    pl.set_defaults(fn=_place)
    se = sub.add_parser("seams", help="measure the seams' continuity from the reflection lines")
    se.add_argument("scene")
    se.add_argument("-o", "--output", required=True, help="SEAMS.json to write (docs/seams.md)")
    se.add_argument("--curves", help="CURVES.json: the reflection lines as 3D polylines")
    se.add_argument("--png", help="overlay: the stripes as a zebra, the seams by class")
    se.add_argument("--bezier-seams", action="store_true",
                    help="also the seams between the Bezier patches inside a face")
    se.add_argument("--samples", type=int, default=32, help="samples per pair of patch sides")
    se.add_argument("--width", type=int, help="the visibility pass's width (default: camera's)")
    for k in ("g0-break", "g1-kink-deg", "normal-jump-deg"):
        se.add_argument("--" + k, type=float, help="threshold (default: docs/seams.md)")
    se.set_defaults(fn=_seams)
    return p


def main(argv=None):
    args = parser().parse_args(argv)
    try:
        args.fn(args)
    except (SceneError, CLibError, OSError, ValueError, MemoryError) as e:
        if isinstance(e, Cancelled):
            print("cylinderlight: cancelled", file=sys.stderr)
            return 130
        msg = str(e).splitlines()[0] if str(e) else type(e).__name__
        print(f"cylinderlight: error: {msg}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("cylinderlight: cancelled", file=sys.stderr)
        return 130
    return 0


if __name__ == "__main__":
    sys.exit(main())
