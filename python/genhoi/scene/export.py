"""Exporting a scene: ``first_frame.png``, ``camera.json`` and a self-contained ``scene.xml``."""

from __future__ import annotations

import shutil
from dataclasses import dataclass
from pathlib import Path

import mujoco

from ..camera import Camera
from ..io import atomic_write, write_png
from .render import RenderQuality, SceneRenderer
from .spec import MeshAssets, Scene, build_spec


@dataclass(frozen=True)
class ExportedScene:
    """Paths written by :func:`export_scene` and the calibrated camera."""

    first_frame: Path
    camera_json: Path
    scene_xml: Path
    camera: Camera


def export_scene(
    scene: Scene,
    out_dir: str | Path,
    mesh_assets: MeshAssets = MeshAssets.REFERENCE,
    quality: RenderQuality = RenderQuality.FINE,
) -> ExportedScene:
    """Writes ``first_frame.png``, ``camera.json`` and ``scene.xml`` into ``out_dir``.

    ``scene.xml`` loads with plain ``mujoco.MjModel.from_xml_path``; the object mesh is inline,
    the robot meshes are found through an absolute ``meshdir`` (``MeshAssets.REFERENCE``) or
    copied to ``out_dir/meshes`` (``MeshAssets.COPY``).
    """
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    spec = build_spec(scene)
    model = spec.compile()
    camera_spec = scene.camera
    size = (camera_spec.width, camera_spec.height)
    with SceneRenderer(model, *size, camera_spec.name, scene.robot, quality) as renderer:
        rgb = renderer.render_rgb()
        camera = renderer.camera()
    first_frame = write_png(out_dir / "first_frame.png", rgb)
    camera_json = camera.to_json(out_dir / "camera.json")
    if mesh_assets is MeshAssets.COPY:
        source = Path(spec.meshdir)
        target = out_dir / "meshes"
        target.mkdir(exist_ok=True)
        for mesh in spec.meshes:
            if mesh.file:
                shutil.copy2(source / mesh.file, target / mesh.file)
        spec.meshdir = "meshes"
    xml = _full_precision_xml(spec)
    scene_xml = atomic_write(out_dir / "scene.xml", lambda tmp: Path(tmp).write_text(xml))
    return ExportedScene(first_frame, camera_json, scene_xml, camera)


def _numbers(values) -> str:
    return " ".join(repr(float(value)) for value in values)


def _full_precision_xml(spec: mujoco.MjSpec) -> str:
    """``spec.to_xml()`` with body/camera poses and keyframes at full double precision (MuJoCo's
    writer rounds to 6 significant digits, ~1e-6 rad on the robot's joint origins)."""
    import xml.etree.ElementTree as ElementTree

    root = ElementTree.fromstring(spec.to_xml())
    orientation_attributes = ("axisangle", "euler", "xyaxes", "zaxis")
    for tag, lookup in (("body", spec.body), ("camera", spec.camera)):
        for element in root.iter(tag):
            name = element.get("name")
            item = lookup(name) if name else None
            if item is None:
                continue
            element.set("pos", _numbers(item.pos))
            if not any(attribute in element.attrib for attribute in orientation_attributes):
                element.set("quat", _numbers(item.quat))
    for element in root.iter("key"):
        key = spec.key(element.get("name")) if element.get("name") else None
        if key is not None:
            element.set("qpos", _numbers(key.qpos))
    ElementTree.indent(root)
    return ElementTree.tostring(root, encoding="unicode") + "\n"
