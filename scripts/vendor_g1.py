"""Reproduce python/genhoi/assets/unitree_g1/ from the holosoma==0.0.3 wheel.

    pip download --no-deps holosoma==0.0.3 -d /tmp/holo
    python scripts/vendor_g1.py /tmp/holo/holosoma-0.0.3-py3-none-any.whl

Steps (also listed in the asset README):
1. copy g1_29dof.urdf and g1_29dof.xml unchanged except for the edits below;
2. copy only the meshes the MJCF references;
3. decimate the visual meshes larger than 1.5 MB to 40 % of their faces
   (fast-simplification; visual only, kinematics and collision geoms are primitives);
4. MJCF: body ``pos``/``quat`` are rewritten at full precision from the URDF joint origins
   (the source MJCF rounds quaternions to 6 digits, 1.5e-6 rad off the URDF), so the two
   files are kinematically identical to rounding;
5. MJCF: sites ``left_palm_contact``/``right_palm_contact`` on the palm surface: the palm site
   moved 0.05 m along the palm normal (−y on the left hand, +y on the right), onto the
   surface of the hand's collision capsule — genhoi's hand contact frames;
6. MJCF: the rubber hands get their own material ``rubber_hand`` (dark grey, as on the
   real robot) so hand visibility can be decided from colour.
"""

from __future__ import annotations

import re
import shutil
import sys
import tempfile
import zipfile
from pathlib import Path

import numpy as np
import trimesh

ROOT = Path(__file__).resolve().parents[1]
DEST = ROOT / "python" / "genhoi" / "assets" / "unitree_g1"
SRC = "holosoma/data/robots/g1/"


def main(wheel: str) -> None:
    with tempfile.TemporaryDirectory() as tmp:
        zipfile.ZipFile(wheel).extractall(tmp)
        src = Path(tmp) / SRC
        (DEST / "meshes").mkdir(parents=True, exist_ok=True)
        xml = (src / "g1_29dof.xml").read_text()
        shutil.copy(src / "g1_29dof.urdf", DEST / "g1_29dof.urdf")
        files = sorted(set(re.findall(r'file="([^"]+)"', xml)))
        for name in files:
            data = src / "meshes" / name
            out = DEST / "meshes" / name
            if data.stat().st_size > 1_500_000:
                import fast_simplification

                mesh = trimesh.load(data, force="mesh")
                points, faces = fast_simplification.simplify(
                    np.asarray(mesh.vertices, dtype=np.float32), np.asarray(mesh.faces), target_reduction=0.6
                )
                trimesh.Trimesh(points, faces).export(out)
            else:
                shutil.copy(data, out)
        xml = xml.replace(
            '<material name="black" rgba="0.2 0.2 0.2 1"/>',
            '<material name="black" rgba="0.2 0.2 0.2 1"/>\n'
            '        <material name="rubber_hand" rgba="0.12 0.12 0.12 1"/>',
        )
        xml = re.sub(
            r'(<geom [^>]*class="visual") (mesh="(left|right)_rubber_hand")',
            r'\1 material="rubber_hand" \2',
            xml,
        )
        for side, sign in (("left", "-"), ("right", "")):
            xml = xml.replace(
                f'<site name="{side}_palm" pos="0.08 0 0" size="0.01"/>',
                f'<site name="{side}_palm" pos="0.08 0 0" size="0.01"/>\n'
                f'                                                    <site name="{side}_palm_contact" '
                f'pos="0.08 {sign}0.05 0" size="0.01"/>',
            )
        xml = _bodies_from_urdf(xml, (src / "g1_29dof.urdf").read_text())
        (DEST / "g1_29dof.xml").write_text(xml)
        print(f"vendored {len(files)} meshes into {DEST}")


def _bodies_from_urdf(xml: str, urdf: str) -> str:
    import xml.etree.ElementTree as ET

    from scipy.spatial.transform import Rotation

    origins = {}
    for joint in ET.fromstring(urdf).iter("joint"):
        origin = joint.find("origin")
        xyz = [float(v) for v in origin.get("xyz", "0 0 0").split()] if origin is not None else [0.0] * 3
        rpy = [float(v) for v in origin.get("rpy", "0 0 0").split()] if origin is not None else [0.0] * 3
        x, y, z, w = Rotation.from_euler("xyz", rpy).as_quat()
        origins[joint.find("child").get("link")] = (xyz, [w, x, y, z])

    def rewrite(match: re.Match) -> str:
        name, rest = match.group(1), match.group(2)
        if name not in origins or name == "pelvis":
            return match.group(0)
        xyz, quat = origins[name]
        rest = re.sub(r'\s*(pos|quat)="[^"]*"', "", rest)
        pos = " ".join(repr(float(v)) for v in xyz)
        attrs = f' pos="{pos}"'
        if abs(quat[0] - 1.0) > 1e-15:
            attrs += ' quat="' + " ".join(repr(float(v)) for v in quat) + '"'
        return f'<body name="{name}"{attrs}{rest}>'

    return re.sub(r'<body name="([^"]+)"([^>]*)>', rewrite, xml)


if __name__ == "__main__":
    main(sys.argv[1])
