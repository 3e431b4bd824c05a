# CylinderLight: the workbench. Commands, objects and Qt windows are imported only when the
# workbench is first activated, so FreeCAD's start stays fast.


class CylinderLightWorkbench(Workbench):  # noqa: F821 (FreeCADGui provides Workbench here)
    MenuText = "CylinderLight"
    ToolTip = ("Surfaces under rows of fluorescent tubes (Nishita, Takita, Nakamae): lamp rigs, "
               "exact renders of the 3D view, stripes, illuminance, before/after comparison")

    def __init__(self):
        from freecad_cylinderlight.paths import icon
        self.__class__.Icon = icon("CylinderLight.svg")

    def Initialize(self):
        from freecad_cylinderlight import commands
        commands.register()
        self.appendToolbar("CylinderLight", commands.TOOLBAR)
        self.appendMenu("CylinderLight", commands.MENU)

    def ContextMenu(self, recipient):
        from freecad_cylinderlight import commands
        self.appendContextMenu("CylinderLight", commands.CONTEXT)

    def GetClassName(self):
        return "Gui::PythonWorkbench"


Gui.addWorkbench(CylinderLightWorkbench())  # noqa: F821
