"""One base class for the Python proxies of CylinderLight's document objects and view providers.

FreeCAD saves a proxy's state in the .FCStd through ``dumps``/``loads`` (0.21 and 1.x) or
``__getstate__``/``__setstate__`` (0.20 and before); the base class defines the former and aliases
the latter, so a file written by one version reopens in the other. The objects keep everything that
matters in FreeCAD properties, which FreeCAD saves itself; the proxy state is only the type tag.
"""


class Proxy:
    """Base of object proxies: ``properties`` lists (type, name, group, tooltip, default)."""

    Type = "CylinderLight"
    properties = ()

    def __init__(self, obj):
        obj.Proxy = self
        self.ensure_properties(obj)

    def ensure_properties(self, obj):
        """Add the properties an object lacks (new objects, or files from an older version)."""
        for kind, name, group, tip, default in self.properties:
            if name not in obj.PropertiesList:
                obj.addProperty(kind, name, group, tip)
                if isinstance(default, list) and kind == "App::PropertyEnumeration":
                    setattr(obj, name, default)
                    setattr(obj, name, default[0])
                elif default is not None:
                    setattr(obj, name, default)

    def onDocumentRestored(self, obj):
        self.ensure_properties(obj)

    def dumps(self):
        return {"Type": self.Type}

    def loads(self, state):
        if isinstance(state, dict) and "Type" in state:
            self.Type = state["Type"]

    __getstate__ = dumps
    __setstate__ = loads


class ViewProxy:
    """Base of view-provider proxies: an icon from resources/icons; double-click opens the
    subclass's task panel through ``edit(obj)``."""

    icon = "CylinderLight.svg"

    def __init__(self, vobj):
        vobj.Proxy = self
        self.Object = vobj.Object

    def attach(self, vobj):
        self.Object = vobj.Object

    def getIcon(self):
        from .paths import icon
        return icon(self.icon)

    def setEdit(self, vobj, mode=0):
        if mode != 0:
            return None
        self.edit(vobj.Object)
        return True

    def unsetEdit(self, vobj, mode=0):
        import FreeCADGui
        FreeCADGui.Control.closeDialog()
        return True

    def doubleClicked(self, vobj):
        import FreeCADGui
        FreeCADGui.ActiveDocument.setEdit(vobj.Object.Name)
        return True

    def dumps(self):
        return None

    def loads(self, state):
        return None

    __getstate__ = dumps
    __setstate__ = loads
