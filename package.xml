<?xml version="1.0" encoding="UTF-8" standalone="no" ?>
<package format="1" xmlns="https://wiki.freecad.org/Package_Metadata">
  <name>CylinderLight</name>
  <description>Free-form surfaces under rows of fluorescent tubes, rendered exactly on the CAD surfaces after Nishita, Takita and Nakamae, "A Shading Model of Parallel Cylindrical Light Sources": lamp rigs in the document, renders of the 3D view with shadows, stripes and illuminance in lux, before/after comparison.</description>
  <version>0.1.0</version>
  <date>2026-12-13</date>
  <maintainer email="">CylinderLight developers</maintainer>
  <license file="LICENSE">LGPL-2.1-or-later</license>
  <icon>freecad_cylinderlight/resources/icons/CylinderLight.svg</icon>
  <content>
    <workbench>
      <name>CylinderLight</name>
      <classname>CylinderLightWorkbench</classname>
      <subdirectory>./</subdirectory>
      <icon>freecad_cylinderlight/resources/icons/CylinderLight.svg</icon>
      <freecadmin>0.20.0</freecadmin>
      <pythonmin>3.8</pythonmin>
      <tag>rendering</tag>
      <tag>surface quality</tag>
      <tag>lighting</tag>
    </workbench>
  </content>
  <depend type="python">numpy</depend>
  <depend type="python" optional="true">OpenEXR</depend>
</package>
