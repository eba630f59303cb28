"""Robot descriptions shipped inside PyPI packages, prepared for MuJoCo and the pipeline alike.

The Franka Panda comes from ``example-robot-data`` (the franka_ros description: URDF, DAE visual
meshes, STL collision meshes). MuJoCo cannot read DAE, so ``panda_urdf()`` writes one derived
URDF once per cache: the same kinematics and collision meshes, each DAE visual split into OBJ
sub-meshes that keep their material colour (decimated to a fifth of the faces, which keeps the
silhouette and makes software rendering fast). The simulator renders that file and the pipeline
reconstructs the arm from that same file, so the meshes the camera sees are the ones it models.
"""

from __future__ import annotations

import hashlib
import importlib.metadata
import os
import shutil
import xml.etree.ElementTree as ET
from pathlib import Path

import numpy as np

from r2rdreamer.core.errors import InputError

BUILDER_VERSION = "3"
VISUAL_FACE_FRACTION = 0.2  # decimated visuals: ~27k triangles for the whole arm, 3x faster to render
_PANDA_URDF = "cmeel.prefix/share/example-robot-data/robots/panda_description/urdf/panda.urdf"
_PACKAGE_PREFIX = "package://example-robot-data/robots/panda_description/"

PANDA_ARM_JOINTS = tuple(f"panda_joint{i}" for i in range(1, 8))
PANDA_FINGER_JOINTS = ("panda_finger_joint1", "panda_finger_joint2")
PANDA_BASE_LINK = "panda_link0"
PANDA_EE_LINK = "panda_hand_tcp"  # tool centre point between the fingertips
PANDA_FINGER_OPEN_M = 0.04  # per finger


def cache_dir() -> Path:
    """Where derived assets are written: ``$R2RDREAMER_CACHE`` or ``~/.cache/r2rdreamer``."""
    return Path(os.environ.get("R2RDREAMER_CACHE", Path.home() / ".cache" / "r2rdreamer"))


def source_panda_urdf() -> Path:
    """The Panda URDF inside the installed ``example-robot-data`` wheel."""
    try:
        dist = importlib.metadata.distribution("example-robot-data")
    except importlib.metadata.PackageNotFoundError:
        raise InputError("package example-robot-data is not installed (run make install)") from None
    path = Path(dist.locate_file(_PANDA_URDF))
    if not path.is_file():
        raise InputError("example-robot-data has no Panda URDF at the expected place", str(path))
    return path


def panda_urdf() -> Path:
    """Path to the derived Panda URDF (OBJ visuals with colours), building it on first use."""
    src = source_panda_urdf()
    key = hashlib.sha256(src.read_bytes() + BUILDER_VERSION.encode()).hexdigest()[:12]
    out = cache_dir() / "robots" / f"panda-{key}"
    urdf = out / "panda.urdf"
    if urdf.is_file():
        return urdf
    tmp = out.with_name(f".{out.name}.partial-{os.getpid()}")
    shutil.rmtree(tmp, ignore_errors=True)
    (tmp / "meshes").mkdir(parents=True)
    try:
        _write_derived_urdf(src, tmp)
        out.parent.mkdir(parents=True, exist_ok=True)
        try:
            os.replace(tmp, out)
        except OSError:  # another process built it first
            shutil.rmtree(tmp, ignore_errors=True)
    except BaseException:
        shutil.rmtree(tmp, ignore_errors=True)
        raise
    return urdf


def _write_derived_urdf(src: Path, out: Path) -> None:
    root_dir = src.parent.parent  # .../panda_description
    tree = ET.parse(src)
    robot = tree.getroot()
    for link in robot.findall("link"):
        for visual in link.findall("visual"):
            mesh = visual.find("geometry/mesh")
            if mesh is None or not mesh.get("filename", "").endswith(".dae"):
                continue
            dae = root_dir / mesh.get("filename").removeprefix(_PACKAGE_PREFIX)
            link.remove(visual)
            for new in _obj_visuals(dae, visual.find("origin"), out / "meshes", link.get("name")):
                link.append(new)
    for mesh in robot.iter("mesh"):
        name = mesh.get("filename", "")
        if name.startswith(_PACKAGE_PREFIX):
            mesh.set("filename", str(root_dir / name.removeprefix(_PACKAGE_PREFIX)))
    mujoco = ET.Element("mujoco")
    ET.SubElement(mujoco, "compiler", discardvisual="false", strippath="false", fusestatic="false")
    robot.insert(0, mujoco)
    tree.write(out / "panda.urdf", encoding="unicode", xml_declaration=True)


def _obj_visuals(dae: Path, origin: ET.Element | None, mesh_dir: Path, link: str) -> list[ET.Element]:
    """One ``<visual>`` per coloured sub-mesh of a DAE file, each an OBJ in the DAE's frame."""
    import trimesh

    scene = trimesh.load(dae, force="scene")
    visuals = []
    for i, node in enumerate(scene.graph.nodes_geometry):
        T, geom_name = scene.graph[node]
        geom = scene.geometry[geom_name]
        mesh = trimesh.Trimesh(geom.vertices, geom.faces, process=False)
        mesh.apply_transform(T)
        if len(mesh.faces) > 1000:
            mesh.merge_vertices()  # DAE faces carry their own vertices; weld them so edges can collapse
            mesh = mesh.simplify_quadric_decimation(percent=1.0 - VISUAL_FACE_FRACTION)
        path = mesh_dir / f"{link}_{i}.obj"
        mesh.export(path)
        rgba = _colour(geom)
        visual = ET.Element("visual", name=f"{link}_visual_{i}")
        if origin is not None:
            visual.append(origin)
        # relative to the URDF's folder, so the cache can be moved
        ET.SubElement(ET.SubElement(visual, "geometry"), "mesh", filename=f"{mesh_dir.name}/{path.name}")
        material = ET.SubElement(visual, "material", name=f"{link}_material_{i}")
        ET.SubElement(material, "color", rgba=" ".join(f"{c:.4f}" for c in rgba))
        visuals.append(visual)
    return visuals


def _colour(geom) -> np.ndarray:
    try:
        rgba = np.asarray(geom.visual.material.main_color, dtype=np.float64) / 255.0
    except AttributeError:
        rgba = np.array([0.8, 0.8, 0.8, 1.0])
    rgba[3] = 1.0
    return rgba


def link_names(urdf: Path) -> list[str]:
    """Link names of a URDF, in file order."""
    return [link.get("name") for link in ET.parse(urdf).getroot().findall("link")]




BUILTIN_URDFS = {"panda": panda_urdf}  # robot name -> builder of the URDF this package ships


def resolve_urdf(name: str | None, urdf: str | None, override: str | Path | None = None) -> Path:
    """The URDF to model a dataset's robot with: ``override`` (a user's ``--urdf``) when given,
    else the recorded path when it exists on this machine, else the built-in description of
    that robot name (a dataset recorded elsewhere stores the other machine's cache path)."""
    if override is not None:
        path = Path(override)
        if not path.is_file():
            raise InputError("URDF not found", str(path))
        return path
    if urdf and Path(urdf).is_file():
        return Path(urdf)
    if name in BUILTIN_URDFS:
        return BUILTIN_URDFS[name]()
    where = f"robot.urdf = {urdf}" if urdf else "robot.urdf"
    raise InputError(f"robot {name!r} has no URDF on this machine; pass its URDF with --urdf", where)
