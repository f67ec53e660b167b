"""A quarter of a thick-walled bushing, meshed by Gmsh with 10-node tetrahedra (MSH 4.1).

Bore radius 9.75 mm, outer radius 20 mm, length 10 mm (the Lamé case of validation.md). Physical
groups: "gap" (the bore surface), "outer", "sym_x" (the plane x = 0), "sym_y" (y = 0), "bottom"
(z = 0), "top" (z = length), and the volume "bushing". Regenerate with

    pip install gmsh==4.13.1
    python example-systems/geometry/quarter_bushing.py

which writes quarter_bushing.msh next to this script (committed, so the tests need no Gmsh).
"""

import os

import gmsh

A, B, LENGTH, SIZE = 9.75e-3, 20e-3, 10e-3, 2.0e-3

gmsh.initialize()
gmsh.option.setNumber("General.Terminal", 0)
gmsh.model.add("quarter_bushing")
outer = gmsh.model.occ.addCylinder(0, 0, 0, 0, 0, LENGTH, B, angle=3.141592653589793 / 2)
inner = gmsh.model.occ.addCylinder(0, 0, -1e-3, 0, 0, LENGTH + 2e-3, A)
body, _ = gmsh.model.occ.cut([(3, outer)], [(3, inner)])
gmsh.model.occ.synchronize()

groups = {"gap": [], "outer": [], "sym_x": [], "sym_y": [], "bottom": [], "top": []}
for dim, tag in gmsh.model.getBoundary(body, oriented=False):
    x, y, z = gmsh.model.occ.getCenterOfMass(dim, tag)
    r = (x * x + y * y) ** 0.5
    if abs(z) < 1e-9:
        groups["bottom"].append(tag)
    elif abs(z - LENGTH) < 1e-9:
        groups["top"].append(tag)
    elif abs(x) < 1e-9:
        groups["sym_x"].append(tag)
    elif abs(y) < 1e-9:
        groups["sym_y"].append(tag)
    elif r < 0.5 * (A + B):
        groups["gap"].append(tag)
    else:
        groups["outer"].append(tag)
for name, tags in groups.items():
    gmsh.model.addPhysicalGroup(2, tags, name=name)
gmsh.model.addPhysicalGroup(3, [t for _, t in body], name="bushing")

gmsh.option.setNumber("Mesh.MeshSizeMax", SIZE)
gmsh.option.setNumber("Mesh.ElementOrder", 2)
gmsh.option.setNumber("Mesh.SecondOrderLinear", 0)
gmsh.option.setNumber("Mesh.MshFileVersion", 4.1)
gmsh.option.setNumber("Mesh.Binary", 0)
gmsh.model.mesh.generate(3)
out = os.path.join(os.path.dirname(os.path.abspath(__file__)), "quarter_bushing.msh")
gmsh.write(out)
gmsh.finalize()
print("wrote", out)
