"""Write the five robosuite arms that bdob-gym ships (``bdob_gym/robots/assets/robosuite/``) from an
installed robosuite 1.5.1, and report how close the shipped arms are to robosuite's.

    pip install "bdob-gym[robosuite]" && python scripts/ship_robosuite_arms.py

For each arm (panda, iiwa, ur5e, kinova3, jaco) the script reads robosuite's
``models/assets/robots/<arm>/robot.xml`` and writes ``<arm>/robot.xml`` and ``<arm>/meshes/*.stl``:

- every element of robot.xml is kept as written (bodies, inertials, joints, actuators, sites, cameras),
  except the **visual geoms** (``contype = conaffinity = 0``), which are removed with the meshes, materials
  and textures only they use: the picture then shows the collision geoms;
- a body without ``<inertial>`` whose inertia MuJoCo infers from its geoms (the fixed base link of iiwa,
  ur5e and kinova3) gets an explicit ``<inertial>`` holding what MuJoCo computes from robosuite's meshes,
  so that removing or reducing geoms changes no mass;
- each **collision mesh** is replaced by its convex hull (binary STL, the original float32 vertices):
  MuJoCo collides a mesh as its convex hull, so the collisions are those of robosuite's mesh.

MuJoCo moves a mesh to its own centre of mass and principal axes before storing its float32 vertices;
the hull's centre differs from the full mesh's, so the shipped vertices agree with robosuite's in world
coordinates to float32 rounding (about 1e-8 m), not bit for bit. ``tests/test_shipped_arms.py`` checks
dynamics and collision geometry against the installed robosuite: run it after this script.
"""

from __future__ import annotations

import argparse
import hashlib
import importlib.util
import shutil
import struct
import sys
from pathlib import Path
from xml.etree import ElementTree

import mujoco
import numpy as np
from scipy.spatial import ConvexHull

ARMS = ("panda", "iiwa", "ur5e", "kinova3", "jaco")
ROBOSUITE_VERSION = "1.5.1"
STL_ROW = np.dtype([("n", "<f4", 3), ("v", "<f4", (3, 3)), ("a", "<u2")])  # normal, corners, attribute
OUT = Path(__file__).resolve().parents[1] / "bdob_gym" / "robots" / "assets" / "robosuite"


def robosuite_root() -> Path:
    spec = importlib.util.find_spec("robosuite")
    if spec is None or not spec.submodule_search_locations:
        sys.exit("robosuite is not installed: pip install 'bdob-gym[robosuite]'")
    from importlib.metadata import version

    if version("robosuite") != ROBOSUITE_VERSION:
        sys.exit(f"robosuite {version('robosuite')} is installed; the arms come from {ROBOSUITE_VERSION}")
    return Path(next(iter(spec.submodule_search_locations)))


def collides(geom: ElementTree.Element) -> bool:
    return geom.get("contype", "1") != "0" or geom.get("conaffinity", "1") != "0"


def read_stl(path: Path) -> np.ndarray:
    """Triangle corners (n, 3, 3) float32 of a binary STL (MuJoCo reads only binary STL)."""
    raw = path.read_bytes()
    (n,) = struct.unpack_from("<I", raw, 80)
    if len(raw) != 84 + 50 * n:
        raise ValueError(f"{path} is not a binary STL")
    rows = np.frombuffer(raw, dtype=STL_ROW, offset=84)
    return rows["v"].copy()


def hull_stl(points: np.ndarray) -> bytes:
    """Binary STL of the convex hull of ``points`` (float32), facets wound outwards."""
    points = np.unique(points.astype(np.float32), axis=0)
    hull = ConvexHull(points.astype(float))
    tris = []
    for simplex, eq in zip(hull.simplices, hull.equations, strict=True):
        a, b, c = points[simplex].astype(float)
        if np.dot(np.cross(b - a, c - a), eq[:3]) < 0:
            simplex = simplex[[0, 2, 1]]
        tris.append(simplex)
    tris = np.array(tris)
    rows = np.zeros(len(tris), dtype=STL_ROW)
    rows["v"] = points[tris]
    header = b"convex hull, scripts/ship_robosuite_arms.py".ljust(80, b" ")
    return header + struct.pack("<I", len(tris)) + rows.tobytes()


def inferred_inertials(xml: Path) -> dict[str, dict[str, str]]:
    """Explicit ``<inertial>`` attributes of the bodies whose inertia MuJoCo infers from geoms."""
    root = ElementTree.parse(xml).getroot()
    model = mujoco.MjModel.from_xml_path(str(xml))
    out = {}
    for body in root.iter("body"):
        if body.find("inertial") is None and body.find("geom") is not None:
            b = model.body(body.get("name"))
            out[body.get("name")] = {
                "pos": " ".join(repr(float(v)) for v in b.ipos),
                "quat": " ".join(repr(float(v)) for v in b.iquat),
                "mass": repr(float(b.mass[0])),
                "diaginertia": " ".join(repr(float(v)) for v in b.inertia),
            }
    return out


def ship(arm: str, source: Path, out: Path) -> list[str]:
    """Write the shipped files of ``arm`` from robosuite's folder ``source``; return provenance lines."""
    xml = source / "robot.xml"
    tree = ElementTree.parse(xml)
    root = tree.getroot()
    inertials = inferred_inertials(xml)
    for body in root.iter("body"):
        for geom in [g for g in body.findall("geom") if not collides(g)]:
            body.remove(geom)
        if body.get("name") in inertials:
            inertial = ElementTree.Element("inertial", inertials[body.get("name")])
            body.insert(0, inertial)
    used_meshes = {g.get("mesh") for g in root.iter("geom") if g.get("mesh")}
    used_materials = {g.get("material") for g in root.iter("geom") if g.get("material")}
    asset = root.find("asset")
    used_textures = {m.get("texture") for m in asset.findall("material") if m.get("name") in used_materials}
    for element in list(asset):
        keep = {"mesh": used_meshes, "material": used_materials, "texture": used_textures}.get(element.tag)
        if keep is not None and element.get("name") not in keep:
            asset.remove(element)
    (out / "meshes").mkdir(parents=True, exist_ok=True)
    lines = [f"{arm}/robot.xml: robosuite {ROBOSUITE_VERSION} models/assets/robots/{arm}/robot.xml"]
    for mesh in asset.findall("mesh"):
        relative = mesh.get("file")
        original = source / relative
        shipped = f"meshes/{Path(relative).stem}.stl"
        data = hull_stl(read_stl(original).reshape(-1, 3))
        (out / shipped).write_bytes(data)
        mesh.set("file", shipped)
        digest = hashlib.sha256(original.read_bytes()).hexdigest()[:16]
        lines.append(
            f"{arm}/{shipped}: convex hull of robosuite {ROBOSUITE_VERSION} models/assets/robots/{arm}/"
            f"{relative} (sha256 {digest}...)"
        )
    note = ElementTree.Comment(
        f" Generated by scripts/ship_robosuite_arms.py from robosuite {ROBOSUITE_VERSION} "
        f"models/assets/robots/{arm}/robot.xml (MIT license, ../LICENSE): visual geoms removed, collision "
        "meshes replaced by their convex hulls, explicit inertials where MuJoCo inferred them from geoms. "
    )
    root.insert(0, note)
    ElementTree.indent(tree, space="  ")
    tree.write(out / "robot.xml", encoding="unicode", xml_declaration=False)
    return lines


def main() -> None:
    parser = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    parser.add_argument("--out", type=Path, default=OUT)
    args = parser.parse_args()
    rs = robosuite_root()
    if args.out.exists():
        shutil.rmtree(args.out)
    args.out.mkdir(parents=True)
    license_file = next(
        p
        for p in (rs.parent / f"robosuite-{ROBOSUITE_VERSION}.dist-info" / "LICENSE", rs.parent / "LICENSE")
        if p.is_file()
    )
    shutil.copyfile(license_file, args.out / "LICENSE")
    sources = [
        f"Files shipped from robosuite {ROBOSUITE_VERSION} (https://github.com/ARISE-Initiative/robosuite, "
        "MIT license: LICENSE), written by scripts/ship_robosuite_arms.py.",
        "",
    ]
    for arm in ARMS:
        src = rs / "models" / "assets" / "robots" / arm
        sources += ship(arm, src, args.out / arm)
    (args.out / "SOURCES.txt").write_text("\n".join(sources) + "\n")
    size = sum(p.stat().st_size for p in args.out.rglob("*") if p.is_file())
    print(f"wrote {args.out}: {size / 1e6:.2f} MB")


if __name__ == "__main__":
    main()
