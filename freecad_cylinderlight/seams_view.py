"""Check seams in the workbench: the seams' continuity measured from the exact reflection lines
(cylinderlight.seams, docs/seams.md) in an MDI window: the overlay (the stripes as a zebra, each
seam's samples coloured by class), a table of the seams, worst first, with what changed since the
previous check, and a close-up: clicking a row zooms to the seam's worst point and selects its two
faces in the 3D view. Each check is saved beside the document (<Study>.seams.json, the one before
kept as <Study>.seams.previous.json)."""
import json
import os

import FreeCADGui
from PySide import QtCore, QtGui

from .paths import icon
from .viewer import ImageCanvas, _show, qimage

COLUMNS = ("Object", "Faces", "Class", "Break (pitch)", "Kink (°)", "Curvature jump",
           "Normal jump (°)", "Samples", "Since previous")
CLASS_COLOURS = {"G0": (230, 40, 30), "G1": (250, 160, 0), "G2": (40, 200, 60)}
ZOOM = 24  # half the side of the close-up, in pixels of the overlay


def severity(edge):
    """Sort key: G0 before G1 before G2 before unmeasured, the larger measure first."""
    rank = {"G0": 0, "G1": 1, "G2": 2}.get(edge["class"], 3)
    measure = {"G0": "g0_break", "G1": "g1_kink_deg", "G2": "g2_jump"}.get(edge["class"])
    return rank, -(edge[measure] if measure else 0.0)


def save_check(doc, study, report):
    """Save the report beside the document, the one before kept as previous; returns that
    previous report (None at the first check)."""
    from cylinderlight import imageio
    from .study import result_paths
    stem = os.path.splitext(result_paths(doc, study)["exr"])[0]
    current, previous = stem + ".seams.json", stem + ".seams.previous.json"
    before = None
    if os.path.exists(current):
        with open(current) as f:
            before = json.load(f)
        os.replace(current, previous)
    imageio.write_json(current, {k: v for k, v in report.items() if k != "overlay"})
    return before


def changes_since_previous(doc, study):
    """One line on the seams between the study's last two checks (<Study>.seams.previous.json
    and <Study>.seams.json), edge by edge (cylinderlight.seams.compare): how many got better,
    worse, new or gone, and the worst change; None without two checks. Compare with previous
    shows it under its numbers."""
    from cylinderlight.seams import compare
    from .study import result_paths
    stem = os.path.splitext(result_paths(doc, study)["exr"])[0]
    try:
        with open(stem + ".seams.previous.json") as f:
            before = json.load(f)
        with open(stem + ".seams.json") as f:
            after = json.load(f)
    except (OSError, ValueError):
        return None
    changes = compare(before, after)
    counts = ", ".join(f"{sum(c['change'] == k for c in changes)} {k}"
                       for k in ("better", "worse", "new", "gone"))
    worst = next((c for c in changes if c["change"] in ("worse", "gone")), None)
    return (f"Seams since the previous check (Check seams): {counts}" +
            (f"; worst: {worst['object']} faces {worst['faces'][0] + 1} and "
             f"{worst['faces'][1] + 1}, {worst['change']}" if worst else ""))


class SeamsView(QtGui.QWidget):
    def __init__(self, report, doc, title, previous=None):
        super().__init__()
        from cylinderlight.seams import compare
        self.report, self.doc = report, doc
        changes = compare(previous, report) if previous is not None else []
        self.changes = {(c["object"], tuple(c["faces"])): c["change"] for c in changes}
        self.edges = sorted(report["edges"], key=severity)
        self.setWindowTitle(title)
        self.setWindowIcon(QtGui.QIcon(icon("CylinderLight.svg")))
        self.overlay = report.get("overlay")
        self.canvas, self.zoom = ImageCanvas(), ImageCanvas()
        if self.overlay is not None:
            self.canvas.set_image(qimage(self.overlay))
        self.table = QtGui.QTableWidget(len(self.edges), len(COLUMNS))
        self.table.setHorizontalHeaderLabels(COLUMNS)
        self.table.setSelectionBehavior(QtGui.QAbstractItemView.SelectRows)
        self.table.setEditTriggers(QtGui.QAbstractItemView.NoEditTriggers)
        for i, e in enumerate(self.edges):
            cells = [e["object"], f"{e['faces'][0] + 1} / {e['faces'][1] + 1}",
                     e["class"] or "not seen"]
            cells += ["" if e[k] is None else f"{e[k]:.3g}" for k in
                      ("g0_break", "g1_kink_deg", "g2_jump", "normal_jump_deg")]
            cells.append(str(e["samples"]))
            cells.append(self.changes.get((e["object"], tuple(e["faces"])), ""))
            for j, text in enumerate(cells):
                item = QtGui.QTableWidgetItem(text)
                if j == 2 and e["class"] in CLASS_COLOURS:
                    item.setBackground(QtGui.QColor(*CLASS_COLOURS[e["class"]]))
                self.table.setItem(i, j, item)
        self.table.resizeColumnsToContents()
        counts = {c: sum(e["class"] == c for e in self.edges) for c in CLASS_COLOURS}
        t = report["thresholds"]
        self.info = QtGui.QLabel(
            f"{len(self.edges)} seams: {counts['G0']} G0, {counts['G1']} G1, {counts['G2']} G2 "
            f"(G0 above a break of {t['g0_break']:g} pitch or a normal jump of "
            f"{t['normal_jump_deg']:g}°, G1 above a kink of {t['g1_kink_deg']:g}°) in "
            f"{report['time_s']['total']:.1f} s. Faces are numbered as FreeCAD's Face1, Face2…"
            + ("" if previous is None else "  Since the previous check: " + ", ".join(
                f"{sum(c == k for c in self.changes.values())} {k}"
                for k in ("better", "worse", "new", "gone"))))
        self.info.setWordWrap(True)
        pictures = QtGui.QHBoxLayout()
        pictures.addWidget(self.canvas, 2)
        pictures.addWidget(self.zoom, 1)
        lay = QtGui.QVBoxLayout(self)
        lay.addLayout(pictures, 3)
        lay.addWidget(self.table, 2)
        lay.addWidget(self.info)
        self.table.cellClicked.connect(lambda row, _col: self.select(row))

    def select(self, row):
        """Zoom to the row's worst point and select its faces in the 3D view."""
        e = self.edges[row]
        if e["worst"] is not None and self.overlay is not None:
            x, y = (int(c) for c in e["worst"]["pixel"])
            h, w = self.overlay.shape[:2]
            x0, y0 = min(max(x - ZOOM, 0), max(w - 2 * ZOOM, 0)), min(max(y - ZOOM, 0),
                                                                   max(h - 2 * ZOOM, 0))
            self.zoom.set_image(qimage(self.overlay[y0:y0 + 2 * ZOOM, x0:x0 + 2 * ZOOM]))
        names = {o["label"]: o["name"] for o in self.report.get("objects", ())}
        obj = self.doc.getObject(names.get(e["object"], e["object"])) if self.doc else None
        if obj is not None:
            FreeCADGui.Selection.clearSelection()
            for f in e["faces"]:
                FreeCADGui.Selection.addSelection(obj, f"Face{f + 1}")


def show_seams(report, doc, study, previous=None):
    name = study.Label if study is not None else doc.Label
    return _show(SeamsView(report, doc, f"CylinderLight seams – {name}", previous))
