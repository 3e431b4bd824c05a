"""The command line: ``cylinderlight render | grid | place | batch | seams``, and the plugins'
commands (cylinderlight.loaders: the FreeCAD workbench's ``convert``).

Exit status 0 on success; otherwise one line ``cylinderlight: error: ...`` naming the problem on
stderr and status 2 (bad input) or 130 (interrupted). Progress goes to stderr once a stage has run
for a second.
"""
import argparse
import math
import os
import sys
import time

from . import imageio, loaders
from ._clib import Cancelled, CLibError
from .outputs import check_image_names, check_outputs, safe_name
from .progress import time_left
from .scene import load_scene
from .settings import SceneError, number, setting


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


def _options(args, **keys):
    """The options given (name=scene key), each checked as its key is (settings.setting): an
    option never gets past a bound the scene file is held to. The message names both."""
    return {name: setting(key, getattr(args, name), "--" + name.replace("_", "-"))
            for name, key in keys.items() if getattr(args, name, None) is not None}


def _load(path, outputs):
    """The scene at `path`, once the outputs are known to be none of its files (check_outputs:
    before it is read, and again with the model files it reads)."""
    check_outputs(outputs, [path])
    scene = load_scene(path)
    check_outputs(outputs, scene.inputs)
    return scene


def _render(args):
    from .render import render

    opt = _options(args, width="camera.width", height="camera.height",
                   tolerance="render.tolerance", antialias="render.antialias",
                   coherence_cell="render.coherence_cell", max_work="render.max_work")
    check_image_names(("-o", args.output), ("--png", args.png))
    scene = _load(args.scene, [("-o", args.output), ("--png", args.png),
                               ("--report", args.report)])
    res = render(scene, shadows=False if args.no_shadows else None, on_progress=Progress(),
                 **opt)
    with imageio.written_together():
        res.save(args.output, args.png, args.report, args.exposure)
    for w in res.report["warnings"]:
        print(f"cylinderlight: warning: {w}", file=sys.stderr)
    t = res.report["time_s"]["total"]
    print(f"wrote {os.path.abspath(args.output)}" + (
        f" and {os.path.abspath(args.png)}" if args.png else "") + f" ({t:.2f} s)")


def _grid(args):
    from .studies import false_colour_png, grid_illuminance

    opt = _options(args, tolerance="render.tolerance", max_work="render.max_work")
    scene = _load(args.scene, [("-o", args.output), ("--png", args.png)])
    if not scene.grids:
        raise SceneError(f"{os.path.basename(args.scene)}: grids: the scene has no grid")
    scene = scene.overridden(**opt)
    pngs = _grid_pictures(args.png, [g["name"] for g in scene.grids])
    check_outputs([("-o", args.output)] + [("--png", p) for p in pngs], scene.inputs)
    out = grid_illuminance(scene, on_progress=lambda d, t: Progress()("grid", d, t))
    with imageio.written_together():
        imageio.write_json(args.output, out)
        if args.png:
            for g, path in zip(out["grids"], pngs):
                false_colour_png(g["lux"], path, title=g["name"])
    for path in pngs:
        print(f"wrote {os.path.abspath(path)}")
    for g in out["grids"]:
        print(f"{g['name']}: average {g['average']:.1f} lx, min {g['min']:.1f}, "
              f"max {g['max']:.1f}, uniformity {g['uniformity']:.3f}")
    print(f"wrote {os.path.abspath(args.output)}")


def _grid_pictures(png, names):
    """The grids' pictures: `png` itself for one grid, else `png` with each grid's name (made
    safe for a file name, and told apart by its index when two come out the same) before the
    extension."""
    if not png:
        return []
    if len(names) == 1:
        return [png]
    base, ext = os.path.splitext(png)
    safe = [safe_name(n) for n in names]
    return [f"{base}_{s}{ext}" if safe.count(s) == 1 else f"{base}_{s}_{i}{ext}"
            for i, s in enumerate(safe)]


# place's own options (no scene key): (low, high, low excluded)
PLACE_RANGES = {"cell": (0.0, math.inf, True), "coverage": (0.0, 1.0, True),
                "threshold": (1, math.inf, False)}


def _place(args):
    """``cylinderlight place SCENE -o PLACED [--hitmap PNG]``: the scene with the proposed rigs
    in its lamps (placement.place, or a tunnel fitted with --fit tunnel), the hit map picture."""
    for name, value in _options(args, width="camera.width", height="camera.height").items():
        setattr(args, name, value)
    for name, (lo, hi, lo_open) in PLACE_RANGES.items():
        if getattr(args, name) is not None:
            number(getattr(args, name), "--" + name, lo, hi, lo_open)
    if args.pixels is not None and not all(map(math.isfinite, args.pixels)):
        raise SceneError(f"--pixels must be 4 finite numbers, got {args.pixels}")
    scene = _load(args.scene, [("-o", args.output), ("--hitmap", args.hitmap)])
    with imageio.written_together():
        (_place_tunnel if args.fit == "tunnel" else _place_by_counting)(scene, args)


def _place_by_counting(scene, args):
    """place's rigs from the mirror rays counted on a reference plane (the paper's sec. 6.1)."""
    from . import placement

    opt = {k: getattr(args, k) for k in ("coverage", "threshold", "orientation", "patches",
                                         "objects", "pixels", "width", "height")}
    opt = {k: v for k, v in opt.items() if v is not None}
    if isinstance(opt.get("orientation"), str):
        try:
            opt["orientation"] = float(opt["orientation"])
        except ValueError:
            pass
    prop = placement.place(scene, plane=placement.plane_from_spec(args.plane, scene),
                           cell=args.cell * scene.unit_m if args.cell else None, **opt)
    imageio.write_json(args.output, placement.scene_with_rigs(scene, prop.rigs, args.output,
                                                              args.add))
    if args.hitmap:
        imageio.write_png(args.hitmap, prop.hitmap_rgb())
    f = prop.figures
    print(f"{f['rigs']} rig(s) from {f['region_samples']} samples: "
          f"{100 * f['fraction_in_footprint']:.1f}% of the region reflects inside them, "
          f"{100 * f['predicted_lit_fraction']:.1f}% onto a tube "
          f"(threshold {f['threshold']} hits per 3 x 3 cells, {f['time_s']['total']:.2f} s)")
    print(f"wrote {os.path.abspath(args.output)}" +
          (f" and {os.path.abspath(args.hitmap)}" if args.hitmap else ""))


def _place_tunnel(scene, args):
    """``place --fit tunnel``: the scene's tunnel entry (or a default one, with the options'
    stripes, direction and coverage) fitted to the scene's camera, written as ordinary rigs."""
    from . import placement, tunnel

    index, entry = next(((i, dict(e)) for i, e in enumerate(scene.source.get("lamps", []))
                         if tunnel.is_tunnel(e)), (0, {"fit": "tunnel"}))
    for key, opt in (("stripes", "stripes"), ("direction_deg", "direction"),
                     ("coverage", "coverage")):
        if getattr(args, opt) is not None:
            entry[key] = getattr(args, opt)
    spec = tunnel.spec_from_dict(entry, index, scene.unit_m)
    if scene.camera is None:
        raise placement.PlacementError("a fitted tunnel needs the scene's camera (camera is "
                                       "missing)")
    hits, cam = tunnel.fit_hits(scene, scene.camera, args.width)
    f = tunnel.fit(scene, spec, cam, hits)
    imageio.write_json(args.output, placement.scene_with_rigs(scene, f.rigs, args.output,
                                                              args.add))
    d = f.details
    print(f"a tunnel of {d['rigs']} rig(s), {d['tubes']} tubes at {d['direction_deg']:.1f} deg "
          f"({d['direction_reason']}): {100 * f.coverage:.1f}% of {d['samples']} target "
          f"samples reflect inside it ({d['time_s']:.2f} s)")
    for cause in d["uncovered"].values():
        print(f"  {cause['samples']} not covered: {cause['why']}")
    print(f"wrote {os.path.abspath(args.output)}")


MAX_WORK_HELP = ("run work estimated beyond render.max_work seconds (default 60) instead of "
                 "refusing it")


class _Parser(argparse.ArgumentParser):
    """argparse's parser, whose errors are one line like every other (not its usage block)."""

    def error(self, message):
        command = " ".join(self.prog.split()[1:])  # the subcommand's name, if any
        self.exit(2, f"cylinderlight: error: {command + ': ' if command else ''}{message}\n")


def _batch(args):
    from .batch import load_jobs
    from .batch_cluster import run_batch

    jobs = load_jobs(args.jobs, args.output, {
        "width": args.width, "height": args.height, "antialias": args.antialias,
        "shadows": False if args.no_shadows else None})
    s = run_batch(jobs, args.output, scheduler=args.scheduler, workers=args.workers,
                  resume=args.resume)
    print(f"{s['ok']} ok, {s['failed']} failed of {s['total']} jobs ({s['time_s']:.1f} s): "
          f"{os.path.abspath(os.path.join(args.output, 'index.html'))}")


def _positive_int(text):
    if not text.isdigit() or int(text) < 1:
        raise argparse.ArgumentTypeError(f"must be a whole number of at least 1, got {text!r}")
    return int(text)


def _seams(args):
    from .seams import seams_command

    seams_command(args)


def parser():
    p = _Parser(prog="cylinderlight", description=(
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
    r.add_argument("--max-work", type=float, metavar="SECONDS", help=MAX_WORK_HELP)
    r.add_argument("--no-shadows", action="store_true",
                   help="leave out the shadow stage (the stripes in seconds: most of a full "
                        "render's time is its shadows)")
    r.add_argument("--exposure", type=float, metavar="EV",
                   help="the PNG's exposure, EV at ISO 100: white is 1.2 * 2^EV cd/m^2 "
                        "(default: the stripe peaks' EV, kept in the EXR header either way)")
    r.add_argument("--report", help="JSON report to write")
    r.set_defaults(fn=_render)
    g = sub.add_parser("grid", help="illuminance on the scene's grids (lux)")
    g.add_argument("scene")
    g.add_argument("-o", "--output", required=True)
    g.add_argument("--png", help="false-colour picture of the grid(s) with a lux legend")
    g.add_argument("--tolerance", type=float)
    g.add_argument("--max-work", type=float, metavar="SECONDS", help=MAX_WORK_HELP)
    g.set_defaults(fn=_grid)
    for name, (text, add_arguments, run) in loaders.commands().items():  # the plugins'
        c = sub.add_parser(name, help=text)
        add_arguments(c)
        c.set_defaults(fn=run)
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
    b = sub.add_parser("batch", help="render many parts from several views, on this machine or "
                       "a Dask cluster (docs/batch.md)")
    b.add_argument("jobs", help="a jobs file (JSON) or a directory of CAD files")
    b.add_argument("-o", "--output", required=True, help="directory for the results")
    b.add_argument("--scheduler", help="a Dask scheduler's address, tcp://host:8786 (default: "
                   "worker processes on this machine)")
    b.add_argument("--workers", type=_positive_int, default=2,
                   help="local worker processes (default 2)")
    b.add_argument("--resume", action="store_true", help="skip jobs whose outputs are complete")
    b.add_argument("--width", type=int)
    b.add_argument("--height", type=int)
    b.add_argument("--antialias", type=int)
    b.add_argument("--no-shadows", action="store_true")
    b.set_defaults(fn=_batch)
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


class _Reader:
    """stdout for the run's lines: a reader that goes away (``| head -1``) does not fail a run
    whose outputs are its files; what it would have read goes to /dev/null."""

    def __init__(self, stream):
        self.stream = stream

    def write(self, text):
        return self._safely(self.stream.write, text) or len(text)

    def flush(self):
        self._safely(self.stream.flush)

    def _safely(self, fn, *args):
        try:
            return fn(*args)
        except BrokenPipeError:
            os.dup2(os.open(os.devnull, os.O_WRONLY), self.stream.fileno())
            return None

    def __getattr__(self, name):
        return getattr(self.stream, name)


def main(argv=None):
    args = parser().parse_args(argv)
    stdout, sys.stdout = sys.stdout, _Reader(sys.stdout)
    try:
        args.fn(args)
        sys.stdout.flush()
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
    finally:
        sys.stdout = stdout
    return 0


if __name__ == "__main__":
    sys.exit(main())
