"""Batch checks: the jobs file (docs/batch.md) and running one job (a part seen from one view).

``load_jobs(path, out_dir, overrides)`` reads a JOBS file, or a directory of CAD files with the
defaults (``jobs_from_dict``: the same from a dict), into plain job dicts (picklable: they travel
to Dask workers); ``run_job(job)`` renders one of them
into ``<out>/<part>/<view>/`` (render.exr, render.png, then report.json, each whole or not at
all: a job whose report is there is complete) and returns its summary row. Parts are read once
per process (``_PARTS``): a worker converts a CAD file for its first job of that part only.
Spreading the jobs over processes or machines is batch_cluster's.
"""
import json
import os
import time

import numpy as np

from . import camera as cammod
from .scene import FORMAT, UNITS, SceneError, load_scene

CAD_SUFFIXES = (".step", ".stp", ".iges", ".igs", ".brep", ".brp", ".fcstd")
PART_SUFFIXES = CAD_SUFFIXES + (".bpt",)
#: What a part gets unless the jobs file says otherwise (the workbench's defaults: the fitted
#: light tunnel, black car paint, the stripes without shadows).
DEFAULTS = {"views": ["iso", "front", "top"], "lighting": "tunnel", "width": 480, "height": 360,
            "antialias": 2, "shadows": False, "tolerance": 1e-3, "material": "Black car paint",
            "units": "mm", "run": ["render"], "threads": 0}
PART_KEYS = set(DEFAULTS) | {"name", "file", "scene", "before"}
RUNS = ("render", "grid", "seams")
OUTPUTS = {"exr": "render.exr", "png": "render.png", "grid": "grid.json", "seams": "seams.json",
           "report": "report.json"}  # the report last

_PARTS = {}  # per process: (kind, path, mtime_ns, size, units, material) -> loaded Scene


def _error(where, msg):
    return SceneError(f"{where}: {msg}")


def _file_name(name, where):
    """A part's or view's name: it names a folder under OUTDIR."""
    if not isinstance(name, str) or not name or "/" in name or name.startswith("."):
        raise _error(where, f"must be a file name, got {name!r}")
    return name


def _view_entry(view, where):
    """(folder name, {"view": a named view or a direction} or {"camera": a scene camera}) of a
    view of the jobs file."""
    if isinstance(view, str):
        if view != "scene":
            try:
                cammod.view_direction(view)
            except ValueError as e:
                raise _error(where, e) from None
        return view, {"view": view}
    if isinstance(view, list):
        try:
            cammod.view_direction(view)
        except ValueError as e:
            raise _error(where, e) from None
        return "dir_" + "_".join(f"{c:g}" for c in view), {"view": [float(c) for c in view]}
    if isinstance(view, dict) and set(view) <= {"name", "direction", "camera"} and \
            "name" in view and len(view) == 2:
        name = _file_name(view["name"], where + ".name")
        if "camera" in view:
            if not isinstance(view["camera"], dict):
                raise _error(where + ".camera", "must be a scene-format camera")
            return name, {"camera": view["camera"]}
        return name, _view_entry(view["direction"], where + ".direction")[1]
    raise _error(where, "a view is a name (iso, front, top, ...), a direction [x, y, z], "
                        "{\"name\", \"direction\"} or {\"name\", \"camera\"}")


def _part_jobs(part, defaults, base_dir, where, overrides, out_dir):
    if not isinstance(part, dict):
        raise _error(where, "a part is an object with \"file\" or \"scene\"")
    unknown = set(part) - PART_KEYS
    if unknown:
        raise _error(where, f"unknown key(s) {', '.join(sorted(unknown))} "
                            f"(allowed: {', '.join(sorted(PART_KEYS))})")
    kinds = [k for k in ("file", "scene") if k in part]
    if len(kinds) != 1:
        raise _error(where, "needs exactly one of \"file\" (a CAD or .bpt file) and \"scene\"")
    kind = kinds[0]
    path = part[kind]
    if not isinstance(path, str) or not path:
        raise _error(f"{where}.{kind}", "must be a file name")
    path = os.path.normpath(os.path.join(base_dir, path))
    if kind == "file" and not path.lower().endswith(PART_SUFFIXES):
        raise _error(f"{where}.file", f"{os.path.basename(path)} is none of "
                                      f"{', '.join(PART_SUFFIXES)}")
    s = dict(defaults)
    if kind == "scene":  # a scene brings its own camera and lamps unless the part says otherwise
        s.update(views=["scene"], lighting="scene")
    s.update({k: v for k, v in part.items() if k in DEFAULTS})
    s.update(overrides)
    name = _file_name(part.get("name", os.path.splitext(os.path.basename(path))[0]),
                      f"{where}.name")
    for key, lo, hi in (("width", 1, 16384), ("height", 1, 16384), ("antialias", 1, 16),
                        ("threads", 0, 256)):
        v = s[key]
        if isinstance(v, bool) or not isinstance(v, int) or not lo <= v <= hi:
            raise _error(f"{where}.{key}", f"must be an integer in {lo}..{hi}, got {v!r}")
    if not isinstance(s["shadows"], bool):
        raise _error(f"{where}.shadows", f"must be true or false, got {s['shadows']!r}")
    if isinstance(s["tolerance"], bool) or not isinstance(s["tolerance"], (int, float)) or \
            not 0 < s["tolerance"] <= 0.5:
        raise _error(f"{where}.tolerance", f"must be a number in (0, 0.5], got {s['tolerance']!r}")
    if s["units"] not in UNITS:
        raise _error(f"{where}.units", f"must be 'm' or 'mm', got {s['units']!r}")
    if kind == "file":
        try:
            _material(s["material"])
        except SceneError as e:
            raise _error(f"{where}.material", e) from None
    runs = s["run"]
    if not isinstance(runs, list) or not runs or any(r not in RUNS for r in runs):
        raise _error(f"{where}.run", f"must list what to run, of {', '.join(RUNS)}, "
                                     f"got {runs!r}")
    if "grid" in runs and kind != "scene":
        raise _error(f"{where}.run", "grid needs a part given as a scene with grids")
    lighting = s["lighting"]
    if lighting not in ("tunnel", "scene"):
        if not isinstance(lighting, str):
            raise _error(f"{where}.lighting", "must be \"tunnel\" or a rig file")
        lighting = os.path.normpath(os.path.join(base_dir, lighting))
    elif lighting == "scene" and kind != "scene":
        raise _error(f"{where}.lighting", "\"scene\" is only for a part given as a scene")
    views = s["views"]
    if not isinstance(views, list) or not views:
        raise _error(f"{where}.views", "must be a non-empty list of views")
    jobs, names = [], set()
    for k, view in enumerate(views):
        vname, spec = _view_entry(view, f"{where}.views[{k}]")
        if vname == "scene" and kind != "scene":
            raise _error(f"{where}.views[{k}]", "\"scene\" is only for a part given as a scene")
        if vname in names:
            raise _error(f"{where}.views[{k}]", f"view {vname!r} is listed twice")
        names.add(vname)
        jobs.append(dict(spec, part=name, view_name=vname, kind=kind, path=path,
                         lighting=lighting, material=s["material"], units=s["units"],
                         width=s["width"], height=s["height"], antialias=s["antialias"],
                         shadows=s["shadows"], tolerance=float(s["tolerance"]), run=list(runs),
                         threads=s["threads"], before=part.get("before"),
                         out=os.path.join(out_dir, name, vname)))
    return name, jobs


def load_jobs(path, out_dir, overrides=None):
    """The jobs (one per part and view) of a JOBS file or of a directory of CAD files (each part
    with the defaults); overrides (width, height, antialias, shadows) apply to every job. Errors
    are SceneErrors naming the file and the key."""
    label = os.path.basename(os.path.normpath(path))
    if os.path.isdir(path):
        files = sorted(f for f in os.listdir(path) if f.lower().endswith(PART_SUFFIXES))
        if not files:
            raise SceneError(f"{path}: no CAD file in it ({', '.join(PART_SUFFIXES)})")
        d, base_dir = {"parts": [{"file": f} for f in files]}, os.path.abspath(path)
    else:
        try:
            with open(path) as f:
                d = json.load(f)
        except FileNotFoundError:
            raise SceneError(f"jobs file not found: {path}") from None
        except ValueError as e:
            raise SceneError(f"{label}: not valid JSON ({e})") from None
        base_dir = os.path.dirname(os.path.abspath(path))
    return jobs_from_dict(d, base_dir, label, out_dir, overrides)


def jobs_from_dict(d, base_dir, label, out_dir, overrides=None):
    """The jobs of a jobs file's content d ({"parts", "defaults"}); paths relative to base_dir,
    errors naming `label` and the key."""
    overrides = {k: v for k, v in (overrides or {}).items() if v is not None}
    out_dir = os.path.abspath(out_dir)
    if not isinstance(d, dict) or not isinstance(d.get("parts"), list) or not d["parts"]:
        raise SceneError(f"{label}: parts: must be a non-empty list of parts")
    if set(d) - {"parts", "defaults"}:
        extra = ", ".join(sorted(set(d) - {"parts", "defaults"}))
        raise SceneError(f"{label}: unknown key(s) {extra} (allowed: parts, defaults)")
    defaults = dict(DEFAULTS)
    given = d.get("defaults", {})
    if not isinstance(given, dict) or set(given) - set(DEFAULTS):
        raise SceneError(f"{label}: defaults: an object of {', '.join(sorted(DEFAULTS))}")
    defaults.update(given)
    jobs, names = [], []
    for i, part in enumerate(d["parts"]):
        name, part_jobs = _part_jobs(part, defaults, base_dir, f"{label}: parts[{i}]",
                                     overrides, out_dir)
        if name in names:
            raise SceneError(f"{label}: parts[{i}].name: part {name!r} is listed twice")
        names.append(name)
        jobs += part_jobs
    for i, (part, name) in enumerate(zip(d["parts"], names)):
        before = part.get("before")
        if before is not None and (before not in names or before == name):
            raise SceneError(f"{label}: parts[{i}].before: must name another part of the "
                             f"jobs, got {before!r}")
    return jobs


def outputs(job):
    """The paths a job writes, by kind (exr and png for a render, grid, seams, report)."""
    wanted = {"report"} | ({"exr", "png"} if "render" in job["run"] else set()) | (
        {"grid", "seams"} & set(job["run"]))
    return {k: os.path.join(job["out"], name) for k, name in OUTPUTS.items() if k in wanted}


def completed_row(job):
    """The summary row of a job whose outputs are all there (the report is written last and
    keeps the row), else None."""
    paths = outputs(job)
    if not all(os.path.isfile(p) for p in paths.values()):
        return None
    try:
        with open(paths["report"]) as f:
            row = json.load(f).get("batch")
    except (OSError, ValueError, AttributeError):
        return None
    if not isinstance(row, dict) or (row.get("part"), row.get("view")) != (
            job["part"], job["view_name"]):
        return None
    return {k: v for k, v in row.items() if k != "job"}


def _material(spec):
    """A scene-format material: the dict given, or a preset's (materials.PRESETS)."""
    if isinstance(spec, dict):
        return spec
    from .materials import PRESETS
    if spec not in PRESETS:
        raise SceneError(f"material {spec!r} is neither a preset ({', '.join(PRESETS)}) nor a "
                         "scene-format material")
    return PRESETS[spec]


def _part_scene(job):
    """The part as a loaded Scene without camera and lamps (a scene file: with its own), read
    once per process."""
    from .scene import Scene
    st = os.stat(job["path"])  # a missing file: FileNotFoundError names it
    key = (job["kind"], job["path"], st.st_mtime_ns, st.st_size, job["units"],
           json.dumps(job["material"], sort_keys=True))
    if key not in _PARTS:
        if job["kind"] == "scene":
            scene = load_scene(job["path"])
        else:
            obj = {"cad": job["path"]} if job["path"].lower().endswith(CAD_SUFFIXES) else \
                {"bpt": job["path"]}
            scene = Scene.from_dict({"format": FORMAT, "units": job["units"],
                                     "materials": {"part": _material(job["material"])},
                                     "objects": [dict(obj, material="part")]},
                                    name=os.path.basename(job["path"]))
        _PARTS[key] = scene
    return _PARTS[key]


def _job_scene(job):
    """A shallow copy of the part's scene with the job's lighting, camera and settings."""
    part = _part_scene(job)
    if "camera" in job:
        camera = job["camera"]
    elif job["view"] == "scene":
        if part.camera is None:
            raise SceneError(f"{os.path.basename(job['path'])}: camera is missing (give views)")
        camera = None
    else:
        if part.patches.n == 0:
            raise SceneError(f"{os.path.basename(job['path'])}: the part has no patches")
        lo, hi = part.patches.bounds()
        direction, up = cammod.view_direction(job["view"])
        camera = cammod.fit_camera(np.asarray(lo) / part.unit_m, np.asarray(hi) / part.unit_m,
                                   job["width"], job["height"], direction, up=up)
    scene = part.overridden(camera, job["width"], job["height"],
                            threads=job["threads"] or part.render.threads,
                            tolerance=job["tolerance"])
    scene.warnings = list(part.warnings)
    if job["lighting"] != "scene":
        entries = [{"fit": "tunnel"}] if job["lighting"] == "tunnel" else [
            dict(e) for e in _rig_file_in(job["lighting"], part.unit_m)]
        scene.rigs, scene.tunnels = [], []
        scene._load_lamps(entries)
    return scene


def _rig_file_in(path, unit_m):
    """A rig file's entries in the scene's units (lamps.rig_file gives mm)."""
    from .lamps import rig_file, scale_rig
    return [scale_rig(e, 1e-3 / unit_m) for e in rig_file(path)]


def worst_seams(seams):
    """The summary's seams of a job: per class (G0, G1, G2) how many seams, and the worst by its
    class's measure (a G0's break in row pitches, a G1's kink in degrees, a G2's curvature
    jump), with its faces and pixel (SEAMS.json, docs/seams.md)."""
    from .seams import WORST_BY
    out = {}
    for cls, measure in WORST_BY.items():
        edges = [e for e in seams["edges"] if e["class"] == cls]
        if edges:
            w = max(edges, key=lambda e: e[measure])
            out[cls] = {"count": len(edges), "measure": measure, "worst": w[measure],
                        "object": w["object"], "faces": w["faces"],
                        "pixel": w["worst"]["pixel"] if w["worst"] else None}
    return out


def run_job(job):
    """Run one job (a render, the scene's lux grids, the seams' continuity, or several) and
    write its outputs; returns its summary row (raises on failure)."""
    from . import imageio
    from .render import render
    from .studies import grid_illuminance
    start = time.monotonic()
    scene = _job_scene(job)
    paths = outputs(job)
    row = {"part": job["part"], "view": job["view_name"], "status": "ok", "message": "",
           "time_s": None, "outputs": {k: os.path.relpath(p, os.path.dirname(
               os.path.dirname(job["out"]))) for k, p in paths.items()},
           "coverage": None, "patches": scene.patches.n, "warnings": len(scene.warnings),
           "pid": os.getpid()}
    report = {}
    if "render" in job["run"]:
        res = render(scene, antialias=job["antialias"], shadows=job["shadows"])
        lux = res.channels["illuminance.Y"]
        seen = np.isfinite(lux) & (res.channels["patch.id"] >= 0)
        row.update(coverage=res.report.get("coverage"), render_s=res.report["time_s"]["total"],
                   mean_lux=float(lux[seen].mean()) if seen.any() else None)
        res.save(paths["exr"], paths["png"], None)
        report = res.report
    if "grid" in job["run"]:
        if not scene.grids:
            raise SceneError(f"{os.path.basename(job['path'])}: grids: the scene has no grid "
                             "(run: grid)")
        grids = grid_illuminance(scene)
        imageio.write_json(paths["grid"], grids)
        row["grids"] = [{k: g[k] for k in ("name", "average", "min", "max", "uniformity")}
                        for g in grids["grids"]]
    if "seams" in job["run"]:
        from .seams import measure_seams
        seams = measure_seams(scene)
        imageio.write_json(paths["seams"], seams)
        row["seams"] = worst_seams(seams)
    row["time_s"] = time.monotonic() - start
    report["batch"] = dict(row, job={k: v for k, v in job.items() if k != "out"})
    imageio.write_json(paths["report"], report)  # last: a report says the job is complete
    return row
