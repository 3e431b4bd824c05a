"""Open a CAD file as a document the workbench renders: FreeCAD's ``Gui.open`` does not know
STEP ("File type 'step' not supported": the STEP importer registers as ImportGui), and
ImportGui labels a STEP part after the file's product name, often the translator's ("Open CASCADE
STEP translator 7.6 1") or a placeholder; here the file's name becomes the label, as a user knows
the part."""
import os
import re

import FreeCAD

FILTER = "CAD files (*.step *.stp *.iges *.igs *.brep *.brp)"
#: The label OCCT's STEP translator gives a file's root when the file names no product.
TRANSLATOR_LABEL = re.compile(r"Open CASCADE STEP translator")


def open_cad(path):
    """A new document holding the file's shapes (STEP and IGES through ImportGui when the GUI is
    up, keeping colours and the assembly's structure; else Part), the translator's labels
    replaced by the file's name. Returns the document."""
    if not os.path.isfile(path):
        raise ValueError(f"{path}: no such file")
    stem = os.path.splitext(os.path.basename(path))[0]
    ext = os.path.splitext(path)[1].lower()
    if ext not in (".step", ".stp", ".iges", ".igs", ".brep", ".brp"):
        raise ValueError(f"{path}: not a CAD file this command opens ({FILTER})")
    doc = FreeCAD.newDocument(re.sub(r"\W", "_", stem) or "Model")
    doc.Label = stem
    if FreeCAD.GuiUp and ext not in (".brep", ".brp"):
        import ImportGui
        ImportGui.insert(path, doc.Name)
    else:
        import Part
        Part.insert(path, doc.Name)
    # The file's one top-level object is the part: it takes the file's name (STEP product names
    # are often the translator's or a placeholder such as "the product name"); of several, the
    # ones the translator named do.
    roots = [o for o in doc.Objects if not o.InList]
    for obj in roots if len(roots) == 1 else [o for o in doc.Objects
                                              if TRANSLATOR_LABEL.match(o.Label)]:
        obj.Label = stem
    doc.recompute()
    return doc
