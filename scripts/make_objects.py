"""Build the built-in object set in ``objects/`` (meshes + ``index.json``), reproducibly.

Every object is made from trimesh primitives, surfaces of revolution and manifold3d booleans,
with fixed parameters; the scanned-like objects (tens of thousands of triangles, a noisy
surface) take their noise from fixed seeds, so running this script again writes the same files.
Sizes are realistic everyday sizes in metres (3 to 25 cm on the longest side). Each mesh is
centred on its bounding box; the mesh file's frame is the object frame.

    python scripts/make_objects.py [--out objects]
"""

from __future__ import annotations

import argparse
import json
from collections.abc import Callable
from pathlib import Path

import numpy as np
import trimesh

SECTIONS = 48  # segments around an axis of revolution: smooth enough, files stay small


def revolve(profile: list[tuple[float, float]], sections: int = SECTIONS) -> trimesh.Trimesh:
    """A closed solid of revolution about +Z from a (radius, z) profile that starts and ends on the axis."""
    return trimesh.creation.revolve(np.asarray(profile, float), sections=sections)


def union(*meshes: trimesh.Trimesh) -> trimesh.Trimesh:
    return trimesh.boolean.union(list(meshes), engine="manifold")


def difference(a: trimesh.Trimesh, *b: trimesh.Trimesh) -> trimesh.Trimesh:
    return trimesh.boolean.difference([a, *b], engine="manifold")


def box(extents, center=(0, 0, 0)) -> trimesh.Trimesh:
    return trimesh.creation.box(extents=extents,
                                transform=trimesh.transformations.translation_matrix(center))


def tube(path: np.ndarray, radii: np.ndarray, sections: int = 24) -> trimesh.Trimesh:
    """A closed tube of circular cross-section swept along ``path`` (K,3) with radius ``radii`` (K,)."""
    k = len(path)
    tangents = np.gradient(path, axis=0)
    tangents /= np.linalg.norm(tangents, axis=1, keepdims=True)
    ref = np.array([0.0, 0.0, 1.0])
    rings = []
    for i in range(k):
        t = tangents[i]
        u = np.cross(t, ref)
        u /= np.linalg.norm(u)
        v = np.cross(t, u)
        ang = np.linspace(0, 2 * np.pi, sections, endpoint=False)
        rings.append(path[i] + radii[i] * (np.cos(ang)[:, None] * u + np.sin(ang)[:, None] * v))
    verts = np.vstack(rings + [path[:1], path[-1:]])
    faces = []
    for i in range(k - 1):
        for j in range(sections):
            a, b = i * sections + j, i * sections + (j + 1) % sections
            c, d = a + sections, b + sections
            faces += [[a, b, d], [a, d, c]]
    s0, s1 = k * sections, k * sections + 1
    for j in range(sections):
        faces.append([s0, (j + 1) % sections, j])
        faces.append([s1, (k - 1) * sections + j, (k - 1) * sections + (j + 1) % sections])
    m = trimesh.Trimesh(verts, np.array(faces))
    if m.volume < 0:
        m.invert()
    return m


def rot(angle: float, axis) -> np.ndarray:
    return trimesh.transformations.rotation_matrix(angle, axis)


# --- the objects -------------------------------------------------------------------------


def mug(sections: int = SECTIONS, handle_sections: tuple[int, int] = (40, 16)) -> trimesh.Trimesh:
    """A mug: cup of radius 4 cm, height 9.5 cm; the handle's hole is centred on
    (x, z) = (4.6 cm, 4.75 cm) before centring (the handle lies at +x)."""
    r, h, wall = 0.040, 0.095, 0.004
    body = revolve([(0, 0), (r, 0), (r, h), (r - wall, h), (r - wall, 0.006), (0, 0.006)], sections)
    # a D-shaped handle: a torus standing in the XZ plane, cut to the half outside the cup
    handle = trimesh.creation.torus(major_radius=0.028, minor_radius=0.0065,
                                    major_sections=handle_sections[0], minor_sections=handle_sections[1])
    handle.apply_transform(trimesh.transformations.translation_matrix([r, 0, h / 2]) @ rot(np.pi / 2, [1, 0, 0]))
    handle = difference(handle, box([2 * r - 0.002, 0.1, 0.2], [0, 0, h / 2]))
    return union(body, handle)


def bowl() -> trimesh.Trimesh:
    # a spherical-cap shell 15 cm across and 6 cm deep, 4 mm wall, on a flat 5 cm foot
    R, t, rim = 0.080, 0.004, 0.060
    zs = np.linspace(0.004, rim, 14)
    prof = [(0.0, 0.0), (0.025, 0.0)] + [(np.sqrt(R**2 - (R - z) ** 2), z) for z in zs]
    zi = np.linspace(rim, t + 0.006, 12)
    prof += [(np.sqrt((R - t) ** 2 - (R - z) ** 2), z) for z in zi] + [(0.0, t + 0.006)]
    return revolve(prof)


def cup() -> trimesh.Trimesh:
    # a tapered paper-cup shape, open at the top
    return revolve([(0, 0), (0.027, 0), (0.040, 0.110), (0.0375, 0.110), (0.0248, 0.004), (0, 0.004)])


def bottle() -> trimesh.Trimesh:
    return revolve([(0, 0), (0.033, 0), (0.034, 0.004), (0.034, 0.140), (0.030, 0.160),
                    (0.016, 0.180), (0.013, 0.195), (0.013, 0.225), (0.0145, 0.226),
                    (0.0145, 0.240), (0, 0.240)])


def wine_glass() -> trimesh.Trimesh:
    # foot, stem, and a hollow tulip bowl with a 2 mm wall
    prof = [(0.0, 0.0), (0.035, 0.0), (0.035, 0.003), (0.006, 0.006), (0.004, 0.012), (0.004, 0.085)]
    zo = np.linspace(0.0893, 0.188, 14)
    prof += [(0.040 * np.sqrt((z - 0.088) / 0.1), z) for z in zo]
    zi = np.linspace(0.188, 0.0955, 14)
    prof += [(0.038 * np.sqrt((z - 0.095) / 0.093), z) for z in zi] + [(0.0, 0.095)]
    return revolve(prof)


def tray() -> trimesh.Trimesh:
    outer = box([0.22, 0.15, 0.025])
    cavity = box([0.22 - 0.010, 0.15 - 0.010, 0.025], [0, 0, 0.004])
    return difference(outer, cavity)


def torus_ring() -> trimesh.Trimesh:
    return trimesh.creation.torus(major_radius=0.040, minor_radius=0.010,
                                  major_sections=48, minor_sections=20)


def l_bracket() -> trimesh.Trimesh:
    return union(box([0.12, 0.03, 0.012], [0.06, 0, 0.006]),
                 box([0.012, 0.03, 0.09], [0.006, 0, 0.045]))


def t_handle() -> trimesh.Trimesh:
    grip = trimesh.creation.cylinder(radius=0.012, height=0.12, sections=32)
    grip.apply_transform(trimesh.transformations.translation_matrix([0, 0, 0.10]) @ rot(np.pi / 2, [0, 1, 0]))
    shaft = trimesh.creation.cylinder(radius=0.007, height=0.10, sections=24)
    shaft.apply_translation([0, 0, 0.05])
    return union(grip, shaft)


def banana() -> trimesh.Trimesh:
    s = np.linspace(0, 1, 28)
    ang = (s - 0.5) * 1.6  # an arc of ~92 degrees on a 11 cm radius
    path = np.stack([0.11 * np.sin(ang), np.zeros_like(s), 0.11 * (1 - np.cos(ang))], axis=1)
    radii = 0.004 + 0.014 * np.sin(np.pi * s) ** 0.7
    return tube(path, radii, sections=20)


def dumbbell() -> trimesh.Trimesh:
    a = trimesh.creation.icosphere(subdivisions=2, radius=0.025)
    a.apply_translation([0, 0, -0.055])
    b = trimesh.creation.icosphere(subdivisions=2, radius=0.025)
    b.apply_translation([0, 0, 0.055])
    bar = trimesh.creation.cylinder(radius=0.009, height=0.11, sections=24)
    return union(a, b, bar)


def u_channel() -> trimesh.Trimesh:
    return difference(box([0.05, 0.05, 0.15]), box([0.034, 0.05, 0.16], [0, 0.008 + 0.0001, 0]))


def cross() -> trimesh.Trimesh:
    return union(box([0.14, 0.025, 0.02]), box([0.025, 0.14, 0.02]))


def hex_prism() -> trimesh.Trimesh:
    return trimesh.creation.cylinder(radius=0.025, height=0.10, sections=6)


def ellipsoid() -> trimesh.Trimesh:
    m = trimesh.creation.icosphere(subdivisions=3, radius=1.0)
    m.apply_scale([0.050, 0.035, 0.025])
    return m


def scanned(m: trimesh.Trimesh, edge: float, noise: float, seed: int) -> trimesh.Trimesh:
    """A scanned-looking copy of a solid: subdivided until no edge is longer than ``edge`` [m]
    (tens of thousands of triangles), every vertex moved along its normal by Gaussian noise
    of standard deviation ``noise`` [m] from a fixed seed (the same file every run)."""
    m = m.copy()
    m.merge_vertices()
    v, f = trimesh.remesh.subdivide_to_size(m.vertices, m.faces, max_edge=edge)
    out = trimesh.Trimesh(v, f)
    out.merge_vertices()
    rng = np.random.default_rng(seed)
    out.vertices = out.vertices + out.vertex_normals * rng.normal(0.0, noise, (len(out.vertices), 1))
    return out


def jug() -> trimesh.Trimesh:
    """A scanned-like jug (a detergent bottle): a revolved body with a shoulder and a neck,
    and a hollow loop handle from the shoulder to the lower body (a concave hole to grasp
    through), with surface noise."""
    body = revolve([(0, 0), (0.045, 0), (0.047, 0.006), (0.047, 0.150), (0.038, 0.175),
                    (0.016, 0.190), (0.016, 0.215), (0, 0.215)], 64)
    s = np.linspace(0, 1, 24)
    ang = np.pi * s
    path = np.stack([0.046 + 0.030 * np.sin(ang), np.zeros_like(s), 0.105 + 0.050 * np.cos(ang)], axis=1)
    handle = tube(path, np.full(len(s), 0.008), sections=20)
    return scanned(union(body, handle), edge=0.0095, noise=0.0002, seed=1)


def drill() -> trimesh.Trimesh:
    """A scanned-like cordless drill: a motor housing (cylinder) with a chuck and bit, a
    slanted pistol grip and a battery pack below it, with surface noise."""
    housing = trimesh.creation.cylinder(radius=0.028, height=0.15, sections=48)
    housing.apply_transform(rot(np.pi / 2, [0, 1, 0]))
    chuck = trimesh.creation.cylinder(radius=0.017, height=0.04, sections=32)
    chuck.apply_transform(trimesh.transformations.translation_matrix([0.094, 0, 0]) @ rot(np.pi / 2, [0, 1, 0]))
    bit = trimesh.creation.cylinder(radius=0.004, height=0.05, sections=16)
    bit.apply_transform(trimesh.transformations.translation_matrix([0.135, 0, 0]) @ rot(np.pi / 2, [0, 1, 0]))
    grip = box([0.034, 0.030, 0.11])
    grip.apply_transform(trimesh.transformations.translation_matrix([-0.025, 0, -0.065]) @ rot(0.25, [0, 1, 0]))
    battery = box([0.085, 0.060, 0.035], [-0.035, 0, -0.125])
    return scanned(union(housing, chuck, bit, grip, battery), edge=0.0075, noise=0.0002, seed=2)


def _cyl(r, h, sections=SECTIONS):
    return lambda: trimesh.creation.cylinder(radius=r, height=h, sections=sections)


def _sphere(r):
    return lambda: trimesh.creation.icosphere(subdivisions=3, radius=r)


#: (id, name, category, maker, how it was made)
OBJECTS: list[tuple[str, str, str, Callable[[], trimesh.Trimesh], str]] = [
    ("cube_5cm", "5 cm cube", "box", lambda: box([0.05, 0.05, 0.05]), "box 5x5x5 cm"),
    ("cube_10cm", "10 cm cube", "box", lambda: box([0.10, 0.10, 0.10]), "box 10x10x10 cm"),
    ("cereal_box", "cereal box", "box", lambda: box([0.19, 0.06, 0.25]), "box 19x6x25 cm"),
    ("book", "paperback book", "box", lambda: box([0.18, 0.12, 0.03]), "box 18x12x3 cm"),
    ("bar", "long bar", "box", lambda: box([0.20, 0.03, 0.03]), "box 20x3x3 cm"),
    ("soap_bar", "soap bar", "box", lambda: box([0.09, 0.06, 0.03]), "box 9x6x3 cm"),
    ("can", "soda can", "cylinder", _cyl(0.033, 0.122), "cylinder r 3.3 cm, h 12.2 cm, 48 sides"),
    ("marker", "marker pen", "cylinder", _cyl(0.009, 0.13, 24), "cylinder r 0.9 cm, h 13 cm, 24 sides"),
    ("tuna_can", "tuna can", "cylinder", _cyl(0.043, 0.035), "cylinder r 4.3 cm, h 3.5 cm, 48 sides"),
    ("hex_prism", "hexagonal prism", "cylinder", hex_prism, "6-sided prism r 2.5 cm, h 10 cm"),
    ("ball_small", "tennis ball", "sphere", _sphere(0.033), "icosphere r 3.3 cm, 3 subdivisions"),
    ("ball_large", "large ball", "sphere", _sphere(0.060), "icosphere r 6 cm, 3 subdivisions"),
    ("capsule", "capsule", "capsule",
     lambda: trimesh.creation.capsule(height=0.08, radius=0.02, count=[24, 24]),
     "capsule r 2 cm, cylinder part 8 cm"),
    ("cone", "cone", "cone", lambda: trimesh.creation.cone(radius=0.04, height=0.10, sections=SECTIONS),
     "cone r 4 cm, h 10 cm"),
    ("ellipsoid", "ellipsoid", "ellipsoid", ellipsoid, "icosphere scaled to semi-axes 5 x 3.5 x 2.5 cm"),
    ("mug", "mug with handle", "mug", mug,
     "revolved cup r 4 cm h 9.5 cm wall 4 mm, union half torus handle (manifold)"),
    ("bowl", "bowl", "bowl", bowl, "revolved spherical-cap shell 16 cm across on a foot"),
    ("cup", "paper cup", "cup", cup, "revolved tapered open cup, wall ~2.5 mm"),
    ("bottle", "bottle with neck", "bottle", bottle, "revolved solid bottle profile, 24 cm"),
    ("wine_glass", "wine glass", "glass", wine_glass, "revolved foot, stem and hollow bowl"),
    ("torus_ring", "ring", "torus", torus_ring, "torus R 4 cm, r 1 cm"),
    ("l_bracket", "L-bracket", "bracket", l_bracket, "union of two boxes (manifold)"),
    ("t_handle", "T-shaped handle", "handle", t_handle, "union of two cylinders (manifold)"),
    ("banana", "banana", "banana", banana, "tube swept along a 92-degree arc, tapered ends"),
    ("tray", "shallow tray", "tray", tray, "box 22x15x2.5 cm minus cavity (manifold), 5 mm walls"),
    ("dumbbell", "dumbbell", "dumbbell", dumbbell, "two spheres r 2.5 cm joined by a bar (manifold)"),
    ("u_channel", "U-channel", "bracket", u_channel, "box minus slot (manifold)"),
    ("cross", "plus-shaped block", "bracket", cross, "union of two boxes (manifold)"),
    ("jug", "jug with handle (scanned-like)", "bottle", jug,
     "revolved body r 4.7 cm h 21.5 cm union loop handle (manifold), subdivided to 9.5 mm edges, "
     "0.2 mm normal noise (seed 1)"),
    ("drill", "cordless drill (scanned-like)", "tool", drill,
     "union of housing, chuck, bit, slanted grip, battery (manifold), subdivided to 7.5 mm edges, "
     "0.2 mm normal noise (seed 2)"),
]


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", default=str(Path(__file__).resolve().parent.parent / "objects"))
    args = ap.parse_args()
    out = Path(args.out)
    (out / "meshes").mkdir(parents=True, exist_ok=True)
    index = []
    for oid, name, category, make, how in OBJECTS:
        m = make()
        m.merge_vertices()
        m.apply_translation(-m.bounds.mean(axis=0))
        if not m.is_watertight or m.volume <= 0:
            raise SystemExit(f"{oid}: not a watertight solid (watertight={m.is_watertight}, volume={m.volume})")
        ext = m.extents
        if not (0.03 - 1e-9 <= ext.max() <= 0.25 + 1e-9):
            raise SystemExit(f"{oid}: longest side {ext.max():.3f} m outside 3-25 cm")
        convex = m.volume / m.convex_hull.volume > 0.999
        rel = f"meshes/{oid}.obj"
        text = trimesh.exchange.obj.export_obj(m, include_normals=False, include_color=False,
                                               include_texture=False, digits=6, header=None)
        (out / rel).write_text(text)
        index.append({"id": oid, "name": name, "category": category, "file": rel,
                      "convex": bool(convex), "made": how,
                      "extents_m": [round(float(e), 4) for e in ext], "faces": len(m.faces)})
        print(f"{oid:12s} {len(m.faces):5d} faces  {ext.round(3)}  convex={convex}")
    doc = {"name": "builtin", "description": "mgg's built-in everyday objects, made by scripts/make_objects.py",
           "units": "m", "objects": index}
    (out / "index.json").write_text(json.dumps(doc, indent=1) + "\n")
    print(f"{len(index)} objects -> {out}")


if __name__ == "__main__":
    main()
