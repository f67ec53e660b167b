"""A sector of the reference pump's cylinder block around one bore, with its two neighbouring
bores, meshed by Gmsh with 10-node tetrahedra (MSH 4.1): the "better model" of the bushing's
support (physics.md §7), for influence matrices from a mesh (`influence::MeshInfluence`).

Geometry (reference-pump.md): pitch radius 42.08 mm, bores 19.504 mm at 0° and ±40° (nine
pistons), block outer radius 56.7 mm, an inner radius of 20 mm for the shaft (not in the data),
block length 69.44 mm with the bores 59.49 mm deep from the top face (the rest, the kidney
canal, is not modelled). The sector spans ±60°; its cut faces are left free, the bottom face
(valve plate) is held. One material (the bushing is not a separate part here).

Coordinates: z = 0 at the block's top face, z < 0 into the block; the reference bore's axis is
the z axis through (R_B, 0).

Physical groups: "gap" (the reference bore over the bushing, 0.5 … 34.6 mm deep), "chamber"
(the reference bore deeper than the bushing, and its bottom), "bore_top" (the reference bore's
first 0.5 mm, at case pressure), for each neighbouring bore its part deeper than the bushing
and its part over the bushing ("lead_chamber", "lead_gap" for the bore at +40°, ahead in the
direction of rotation y; "trail_chamber", "trail_gap" for the one at -40°; their first 0.5 mm
are "case"), "case" (top face and outer surfaces), "cut" (the sector's cut faces), "support"
(the bottom face), and the volume "block". Regenerate with

    pip install gmsh==4.13.1
    python example-systems/geometry/block_sector.py

which writes block_sector.msh next to this script (committed, so the tests need no Gmsh).
"""

import math
import os

import gmsh

R_B, R_BORE, R_OUT, R_IN = 42.08e-3, 19.504e-3 / 2, 56.7e-3, 20e-3
LENGTH, DEPTH, L_E, L_F = 69.44e-3, 59.49e-3, 0.5e-3, 34.1e-3
HALF_ANGLE, PITCH = math.radians(60), math.radians(40)
SIZE_GAP, SIZE = 3e-3, 9e-3

gmsh.initialize()
gmsh.option.setNumber("General.Terminal", 0)
gmsh.model.add("block_sector")
occ = gmsh.model.occ
ring = occ.addCylinder(0, 0, -LENGTH, 0, 0, LENGTH, R_OUT, angle=2 * HALF_ANGLE)
occ.rotate([(3, ring)], 0, 0, 0, 0, 0, 1, -HALF_ANGLE)
shaft = occ.addCylinder(0, 0, -LENGTH - 1e-3, 0, 0, LENGTH + 2e-3, R_IN)
# The reference bore in three pieces so that its surface splits at the bushing's ends.
pieces = [(0.0, -L_E), (-L_E, -L_E - L_F), (-L_E - L_F, -DEPTH)]
tools = [(3, shaft)]
for top, bottom in pieces:
    tools.append((3, occ.addCylinder(R_B, 0, bottom, 0, 0, top - bottom + (1e-3 if top == 0 else 0), R_BORE)))
for sign in (-1, 1):
    x, y = R_B * math.cos(sign * PITCH), R_B * math.sin(sign * PITCH)
    for top, bottom in pieces:
        tools.append((3, occ.addCylinder(x, y, bottom, 0, 0, top - bottom + (1e-3 if top == 0 else 0), R_BORE)))
body, _ = occ.cut([(3, ring)], tools)
occ.synchronize()

groups = {k: [] for k in ("gap", "chamber", "bore_top", "lead_chamber", "lead_gap", "trail_chamber", "trail_gap",
                          "case", "cut", "support")}


def inside_bore(tag, cx, cy):
    """Whether a surface lies within the bore around (cx, cy): its bounding box does. (Not its
    centre of mass: that of the block's outer cylinder lies 4.8 mm from the reference axis,
    which put the outer surface into "chamber" in the first version of this script.)"""
    x0, y0, _, x1, y1, _ = occ.getBoundingBox(2, tag)
    tol = 1e-4
    return (x0 > cx - R_BORE - tol and x1 < cx + R_BORE + tol
            and y0 > cy - R_BORE - tol and y1 < cy + R_BORE + tol)


for dim, tag in gmsh.model.getBoundary(body, oriented=False):
    x, y, z = occ.getCenterOfMass(dim, tag)
    if abs(z + LENGTH) < 1e-6:
        groups["support"].append(tag)
    elif abs(z) < 1e-6:
        groups["case"].append(tag)
    elif inside_bore(tag, R_B, 0.0):
        if z > -L_E:
            groups["bore_top"].append(tag)
        elif z > -L_E - L_F:
            groups["gap"].append(tag)
        else:
            groups["chamber"].append(tag)
    elif any(inside_bore(tag, R_B * math.cos(s * PITCH), R_B * math.sin(s * PITCH)) for s in (-1, 1)):
        side = "lead" if y > 0 else "trail"
        if z > -L_E:
            groups["case"].append(tag)
        elif z > -L_E - L_F:
            groups[f"{side}_gap"].append(tag)
        else:
            groups[f"{side}_chamber"].append(tag)
    elif abs(abs(math.atan2(y, x)) - HALF_ANGLE) < 1e-3:
        groups["cut"].append(tag)
    else:
        groups["case"].append(tag)
for name, tags in groups.items():
    gmsh.model.addPhysicalGroup(2, tags, name=name)
gmsh.model.addPhysicalGroup(3, [t for _, t in body], name="block")

# Fine near the reference bore, coarse elsewhere.
field = gmsh.model.mesh.field
dist = field.add("Distance")
field.setNumbers(dist, "SurfacesList", groups["gap"] + groups["chamber"] + groups["bore_top"])
thr = field.add("Threshold")
field.setNumber(thr, "InField", dist)
field.setNumber(thr, "SizeMin", SIZE_GAP)
field.setNumber(thr, "SizeMax", SIZE)
field.setNumber(thr, "DistMin", 1e-3)
field.setNumber(thr, "DistMax", 15e-3)
field.setAsBackgroundMesh(thr)
gmsh.option.setNumber("Mesh.MeshSizeExtendFromBoundary", 0)
gmsh.option.setNumber("Mesh.MeshSizeFromPoints", 0)
gmsh.option.setNumber("Mesh.MeshSizeFromCurvature", 0)
gmsh.option.setNumber("Mesh.ElementOrder", 2)
gmsh.option.setNumber("Mesh.SecondOrderLinear", 0)
gmsh.option.setNumber("Mesh.MshFileVersion", 4.1)
gmsh.option.setNumber("Mesh.Binary", 0)
gmsh.model.mesh.generate(3)
out = os.path.join(os.path.dirname(os.path.abspath(__file__)), "block_sector.msh")
gmsh.write(out)
n_tets = sum(len(t) for t in gmsh.model.mesh.getElementsByType(11)[0:1])
gmsh.finalize()
print("wrote", out, "with", n_tets, "10-node tetrahedra;", {k: len(v) for k, v in groups.items()})
