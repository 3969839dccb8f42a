"""Our JSON scene format v1 (src/scene/json.rs) converted for Mitsuba 3 and Radiance, and the
floor point sets of the peer benchmark.

Only what the Cornell box uses is converted: materials with `reflectance` and `emission`,
surfaces given as `polygon` or `faces`. Anything else in the file (lights, luminaires, sun,
sky, spheres, obj surfaces, mirror/transmission/specular/glazing materials) is refused with
an error rather than dropped.

Units. Lengths are scene units (millimetres for the Cornell box) and are passed through
unchanged: irradiance E = integral of L cos(theta) dw does not depend on the length unit.
Our `emission` is the radiant exitance M of a Lambertian emitter in W/m^2 per channel
(README "Units", ARCHITECTURE "Units"), so both peers get the radiance L = M / pi per
channel; reflectance is the diffuse albedo per channel in both. Our surfaces reflect and
emit on their front side only (counter-clockwise seen from the front); Mitsuba's `diffuse`
BSDF and `area` emitter are one-sided with the same right-hand normal. Radiance's
materials are two-sided, which changes nothing here: no ray from inside the open box can
reach the back of a surface (docs/peers.md).
"""

from __future__ import annotations

import json
import math
import random
from dataclasses import dataclass
from pathlib import Path

ALLOWED_SCENE_KEYS = {"version", "name", "materials", "surfaces", "meshing", "camera",
                      "length_unit", "calculations"}
ALLOWED_MATERIAL_KEYS = {"reflectance", "emission"}


@dataclass
class Material:
    reflectance: tuple[float, float, float]
    emission: tuple[float, float, float]  # radiant exitance M, W/m^2 per channel

    @property
    def emits(self) -> bool:
        return any(e > 0.0 for e in self.emission)

    @property
    def radiance(self) -> tuple[float, float, float]:
        """L = M / pi of a Lambertian emitter, W/(m^2 sr) per channel."""
        return tuple(e / math.pi for e in self.emission)


@dataclass
class Surface:
    name: str
    material: str
    faces: list[list[tuple[float, float, float]]]


@dataclass
class Scene:
    materials: dict[str, Material]
    surfaces: list[Surface]


def _rgb(value, what: str) -> tuple[float, float, float]:
    if isinstance(value, (int, float)):
        return (float(value),) * 3
    if isinstance(value, list) and len(value) == 3:
        return tuple(float(v) for v in value)
    raise ValueError(f"{what}: expected a number or [r, g, b], got {value!r}")


def load(path: Path) -> Scene:
    """Reads a scene file of our format v1, refusing what this converter cannot express."""
    data = json.loads(Path(path).read_text())
    extra = set(data) - ALLOWED_SCENE_KEYS
    if extra:
        raise ValueError(f"{path}: keys not converted for the peers: {sorted(extra)}")
    materials = {}
    for name, m in data["materials"].items():
        extra = set(m) - ALLOWED_MATERIAL_KEYS
        if extra:
            raise ValueError(f"{path}: material {name}: keys not converted: {sorted(extra)}")
        materials[name] = Material(_rgb(m["reflectance"], f"{name}.reflectance"),
                                   _rgb(m.get("emission", 0.0), f"{name}.emission"))
    surfaces = []
    for s in data["surfaces"]:
        faces = [s["polygon"]] if "polygon" in s else s.get("faces")
        if faces is None or set(s) - {"name", "material", "polygon", "faces"}:
            raise ValueError(f"{path}: surface {s.get('name')}: only polygon/faces converted")
        if s.get("material") not in materials:
            raise ValueError(f"{path}: surface {s['name']}: unknown material")
        surfaces.append(Surface(s["name"], s["material"],
                                [[tuple(map(float, v)) for v in f] for f in faces]))
    return Scene(materials, surfaces)


def _sub(a, b):
    return (a[0] - b[0], a[1] - b[1], a[2] - b[2])


def _cross(a, b):
    return (a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0])


def _dot(a, b):
    return a[0] * b[0] + a[1] * b[1] + a[2] * b[2]


def fan(face) -> list[tuple[int, int, int]]:
    """Triangles (0, k, k+1) of a convex polygon, keeping its winding; a non-convex face is
    refused (every face of the Cornell box is convex)."""
    n = _cross(_sub(face[1], face[0]), _sub(face[2], face[0]))
    for k in range(len(face)):
        a, b, c = face[k], face[(k + 1) % len(face)], face[(k + 2) % len(face)]
        if _dot(_cross(_sub(b, a), _sub(c, b)), n) < 0.0:
            raise ValueError("non-convex face: the fan triangulation would be wrong")
    return [(0, k, k + 1) for k in range(1, len(face) - 1)]


# --- Mitsuba 3 -----------------------------------------------------------------------------

def write_ply(path: Path, faces) -> None:
    """An ASCII PLY of the faces' fan triangles (vertices not shared between faces)."""
    verts, tris = [], []
    for f in faces:
        base = len(verts)
        verts.extend(f)
        tris.extend((base + a, base + b, base + c) for a, b, c in fan(f))
    lines = ["ply", "format ascii 1.0", f"element vertex {len(verts)}",
             "property float x", "property float y", "property float z",
             f"element face {len(tris)}", "property list uchar int vertex_indices",
             "end_header"]
    lines += [f"{v[0]!r} {v[1]!r} {v[2]!r}" for v in verts]
    lines += [f"3 {a} {b} {c}" for a, b, c in tris]
    path.write_text("\n".join(lines) + "\n")


def mitsuba_shapes(scene: Scene, workdir: Path) -> dict:
    """The scene's surfaces as Mitsuba `ply` shapes (face normals, one-sided `diffuse` BSDF,
    `area` emitter of radiance M / pi on emitting materials)."""
    workdir.mkdir(parents=True, exist_ok=True)
    shapes = {}
    for k, s in enumerate(scene.surfaces):
        m = scene.materials[s.material]
        ply = workdir / f"{k:02d}_{s.name}.ply"
        write_ply(ply, s.faces)
        shape = {"type": "ply", "filename": str(ply), "face_normals": True,
                 "bsdf": {"type": "diffuse",
                          "reflectance": {"type": "rgb", "value": list(m.reflectance)}}}
        if m.emits:
            shape["emitter"] = {"type": "area",
                                "radiance": {"type": "rgb", "value": list(m.radiance)}}
        shapes[f"s{k:02d}_{s.name}"] = shape
    return shapes


# --- Radiance --------------------------------------------------------------------------------

def radiance_text(scene: Scene) -> str:
    """The scene as Radiance primitives. A non-emitting material is `plastic` with zero
    specularity and roughness (Lambertian, reflectance = colour). An emitting material is an
    `illum` of radiance M / pi whose alternate material is that plastic: Radiance's direct
    calculation samples it as a light source, every other ray sees its diffuse reflectance,
    so it both emits and reflects as our emitter does (a `light` would not reflect, and our
    light's reflectance 0.78 is worth about 0.7% of the floor's irradiance)."""
    out = ["# converted from our JSON scene by bench/peers/scene.py"]
    for name, m in scene.materials.items():
        r, g, b = m.reflectance
        out.append(f"void plastic {name}_diffuse\n0\n0\n5 {r!r} {g!r} {b!r} 0 0")
        if m.emits:
            lr, lg, lb = m.radiance
            out.append(f"void illum {name}\n1 {name}_diffuse\n0\n3 {lr!r} {lg!r} {lb!r}")
    for s in scene.surfaces:
        mod = s.material if scene.materials[s.material].emits else f"{s.material}_diffuse"
        for k, f in enumerate(s.faces):
            coords = " ".join(f"{c!r}" for v in f for c in v)
            out.append(f"{mod} polygon {s.name}.{k}\n0\n0\n{3 * len(f)} {coords}")
    return "\n\n".join(out) + "\n"


# --- point sets ------------------------------------------------------------------------------

SHORT = [(130.0, 65.0), (82.0, 225.0), (240.0, 272.0), (290.0, 114.0)]
TALL = [(423.0, 247.0), (265.0, 296.0), (314.0, 456.0), (472.0, 406.0)]


def _inside(poly, p) -> bool:
    c = False
    for k in range(len(poly)):
        a, b = poly[k], poly[(k + 1) % len(poly)]
        if (a[1] > p[1]) != (b[1] > p[1]):
            if p[0] < a[0] + (p[1] - a[1]) / (b[1] - a[1]) * (b[0] - a[0]):
                c = not c
    return c


def _distance(poly, p) -> float:
    best = math.inf
    for k in range(len(poly)):
        a, b = poly[k], poly[(k + 1) % len(poly)]
        ab = (b[0] - a[0], b[1] - a[1])
        t = ((p[0] - a[0]) * ab[0] + (p[1] - a[1]) * ab[1]) / (ab[0] ** 2 + ab[1] ** 2)
        t = min(max(t, 0.0), 1.0)
        best = min(best, math.hypot(a[0] + t * ab[0] - p[0], a[1] + t * ab[1] - p[1]))
    return best


def reference_sets(reference: Path) -> tuple[list, list, dict]:
    """The clear and near floor points (x, z) of data/reference/cornell_floor_points.json
    (made by examples/calc_points.rs) and their path-traced values keyed by position."""
    data = json.loads(Path(reference).read_text())
    pts = [tuple(p[0]) for p in data["points"]]
    values = {tuple(p[0]): (p[1], p[2]) for p in data["points"]}
    return pts[:data["clear"]], pts[data["clear"]:], values


FLOOR = [(552.8, 0.0), (0.0, 0.0), (0.0, 559.2), (549.6, 559.2)]  # the floor polygon (x, z)
MARGIN = 1.0  # mm: the random points keep this far from the blocks and the walls


def random_points(n: int, seed: int) -> list[tuple[float, float]]:
    """n points uniform over the floor, outside both block footprints, at least MARGIN from
    the blocks and walls (rejection sampling with Python's Mersenne Twister, `seed`)."""
    rng = random.Random(seed)
    out = []
    while len(out) < n:
        p = (rng.uniform(0.0, 552.8), rng.uniform(0.0, 559.2))
        if not _inside(FLOOR, p) or _distance(FLOOR, p) < MARGIN:
            continue
        if any(_inside(b, p) or _distance(b, p) < MARGIN for b in (SHORT, TALL)):
            continue
        out.append((round(p[0], 3), round(p[1], 3)))
    return out


def luminance(rgb) -> float:
    """The Rec. 709 weighting of our `Rgb::luminance`."""
    return 0.2126 * rgb[0] + 0.7152 * rgb[1] + 0.0722 * rgb[2]
