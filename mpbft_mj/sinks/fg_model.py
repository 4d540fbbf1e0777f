"""The rocket as a FlightGear aircraft, generated from the compiled MJCF's geometry.

Writes ``<dir>/mpbft-rocket/``: ``mpbft-rocket-set.xml`` (null flight model, views), and
``Models/mpbft-rocket.xml`` + ``Models/mpbft-rocket.ac`` (an AC3D mesh of every vehicle geom, the
nozzle a separate object turned about the gimbal point by ``/surface-positions/elevator-pos-norm``,
which the stream fills with the gimbal command normalised to the gimbal limit, and, for a 6-DOF
flight's yaw gimbal, by ``/surface-positions/rudder-pos-norm``).

Frames: MuJoCo body (x downrange, y left, z up) -> FlightGear model (x aft, y right, z up) is
``(X, Y, Z) = (-x, -y, z)``, a rotation by 180 deg about z. AC3D files are y-up and FlightGear turns
them z-up, so a FlightGear model point ``(X, Y, Z)`` is written to the .ac file as ``(X, Z, -Y)``.
The model origin is the centre of mass, the point whose position the stream sends.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from ..errors import OutputError
from ..config import Scenario
from ..trace import Shape, VehicleDrawing

AIRCRAFT = "mpbft-rocket"
_SEGMENTS = 32
_RINGS = 12


def _rotation(quat_wxyz: tuple[float, float, float, float]) -> np.ndarray:
    w, x, y, z = quat_wxyz
    return np.array([
        [1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)],
        [2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)],
        [2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)],
    ])


def _cylinder(radius: float, half: float) -> tuple[np.ndarray, list[list[int]]]:
    ang = np.linspace(0.0, 2 * math.pi, _SEGMENTS, endpoint=False)
    ring = np.column_stack([radius * np.cos(ang), radius * np.sin(ang)])
    bottom = np.column_stack([ring, np.full(_SEGMENTS, -half)])
    top = np.column_stack([ring, np.full(_SEGMENTS, half)])
    verts = np.vstack([bottom, top])
    faces = [[i, (i + 1) % _SEGMENTS, _SEGMENTS + (i + 1) % _SEGMENTS, _SEGMENTS + i] for i in range(_SEGMENTS)]
    faces.append(list(range(_SEGMENTS - 1, -1, -1)))
    faces.append(list(range(_SEGMENTS, 2 * _SEGMENTS)))
    return verts, faces


def _ellipsoid(a: float, b: float, c: float) -> tuple[np.ndarray, list[list[int]]]:
    verts = [[0.0, 0.0, -c]]
    for j in range(1, _RINGS):
        phi = -math.pi / 2 + math.pi * j / _RINGS
        for i in range(_SEGMENTS):
            th = 2 * math.pi * i / _SEGMENTS
            verts.append([a * math.cos(phi) * math.cos(th), b * math.cos(phi) * math.sin(th), c * math.sin(phi)])
    verts.append([0.0, 0.0, c])
    top = len(verts) - 1
    faces = [[0, 1 + (i + 1) % _SEGMENTS, 1 + i] for i in range(_SEGMENTS)]
    for j in range(_RINGS - 2):
        r0, r1 = 1 + j * _SEGMENTS, 1 + (j + 1) * _SEGMENTS
        faces += [[r0 + i, r0 + (i + 1) % _SEGMENTS, r1 + (i + 1) % _SEGMENTS, r1 + i] for i in range(_SEGMENTS)]
    last = 1 + (_RINGS - 2) * _SEGMENTS
    faces += [[last + i, last + (i + 1) % _SEGMENTS, top] for i in range(_SEGMENTS)]
    return np.array(verts), faces


def _mesh(shape: Shape) -> tuple[np.ndarray, list[list[int]]]:
    """Vertices (body frame, m) and faces of one geom."""
    s = shape.size_m
    if shape.kind == "cylinder":
        verts, faces = _cylinder(s[0], s[1])
    elif shape.kind == "capsule":
        verts, faces = _cylinder(s[0], s[1])
        for sign in (-1.0, 1.0):
            cap, cap_faces = _ellipsoid(s[0], s[0], s[0])
            cap[:, 2] += sign * s[1]
            base = len(verts)
            verts = np.vstack([verts, cap])
            faces += [[base + i for i in f] for f in cap_faces]
    elif shape.kind == "sphere":
        verts, faces = _ellipsoid(s[0], s[0], s[0])
    elif shape.kind == "ellipsoid":
        verts, faces = _ellipsoid(*s)
    else:  # box
        hx, hy, hz = s
        verts = np.array([[sx * hx, sy * hy, sz * hz] for sz in (-1, 1) for sy in (-1, 1) for sx in (-1, 1)])
        faces = [[0, 2, 3, 1], [4, 5, 7, 6], [0, 1, 5, 4], [2, 6, 7, 3], [0, 4, 6, 2], [1, 3, 7, 5]]
    body = verts @ _rotation(shape.quat_wxyz).T + np.array(shape.pos_m)
    return body, faces


def body_to_ac(points_body_m: np.ndarray) -> np.ndarray:
    """MuJoCo body frame -> FlightGear model frame -> AC3D file coordinates (see module doc)."""
    p = np.asarray(points_body_m, dtype=float)
    fg = np.column_stack([-p[:, 0], -p[:, 1], p[:, 2]])
    return np.column_stack([fg[:, 0], fg[:, 2], -fg[:, 1]])


def ac3d_text(drawing: VehicleDrawing) -> str:
    """An AC3D (.ac) file of every vehicle geom, one object per geom."""
    shapes = list(drawing.shapes)
    materials: list[tuple[float, float, float]] = []
    objects = []
    for shape in shapes:
        rgb = tuple(round(c, 4) for c in shape.rgba[:3])
        if rgb not in materials:
            materials.append(rgb)
        verts, faces = _mesh(shape)
        ac = body_to_ac(verts)
        lines = ["OBJECT poly", f'name "{shape.name}"', f"numvert {len(ac)}"]
        lines += [f"{x:.5f} {y:.5f} {z:.5f}" for x, y, z in ac]
        lines.append(f"numsurf {len(faces)}")
        for face in faces:
            # 0x30: polygon, smooth shaded, two-sided (no dependence on the winding)
            lines += ["SURF 0x30", f"mat {materials.index(rgb)}", f"refs {len(face)}"]
            lines += [f"{i} 0 0" for i in face]
        lines.append("kids 0")
        objects.append("\n".join(lines))
    mats = [
        f'MATERIAL "m{i}" rgb {r:.4f} {g:.4f} {b:.4f}  amb {r:.4f} {g:.4f} {b:.4f}  emis 0 0 0  '
        f"spec 0.3 0.3 0.3  shi 32  trans 0"
        for i, (r, g, b) in enumerate(materials)
    ]
    return "\n".join(["AC3Db", *mats, "OBJECT world", f"kids {len(objects)}", *objects]) + "\n"


def model_xml(scenario: Scenario, drawing: VehicleDrawing) -> str:
    gimbal_z = -drawing.gimbal_offset_m
    limit = scenario.controller.gimbal_limit_deg
    return f"""<?xml version="1.0"?>
<!-- Generated by mpbft-mj (mpbft flightgear-model) from the MJCF geometry; do not edit by hand. -->
<PropertyList>
  <path>{AIRCRAFT}.ac</path>
  <!-- The nozzle turns about the gimbal point ({gimbal_z:.3f} m below the CoM) by the gimbal command,
       sent normalised to the {limit:g} deg gimbal limit. A positive command (nose-up moment) swings
       the exhaust aft (+x in FlightGear's model frame). -->
{_nozzle_rotation("elevator-pos-norm", (0, -1, 0), limit, gimbal_z)}
  <!-- A 6-DOF flight's yaw gimbal, sent as the rudder: a positive command (a moment about the body's
       +x) swings the exhaust to the vehicle's right (-y in the body, +y in FlightGear's model frame). -->
{_nozzle_rotation("rudder-pos-norm", (1, 0, 0), limit, gimbal_z)}
</PropertyList>
"""


def _nozzle_rotation(prop: str, axis: tuple[int, int, int], limit_deg: float, gimbal_z: float) -> str:
    """A ``rotate`` animation of the nozzle about the gimbal point by ``/surface-positions/<prop>``
    (the normalised command, times the gimbal limit)."""
    return f"""  <animation>
    <type>rotate</type>
    <object-name>nozzle</object-name>
    <property>surface-positions/{prop}</property>
    <factor>{limit_deg:g}</factor>
    <center>
      <x-m>0</x-m>
      <y-m>0</y-m>
      <z-m>{gimbal_z:.4f}</z-m>
    </center>
    <axis>
      <x>{axis[0]}</x>
      <y>{axis[1]}</y>
      <z>{axis[2]}</z>
    </axis>
  </animation>"""


def set_xml(scenario: Scenario, drawing: VehicleDrawing) -> str:
    height = drawing.bounding_radius_m
    return f"""<?xml version="1.0"?>
<!-- Generated by mpbft-mj (mpbft flightgear-model); do not edit by hand. -->
<PropertyList>
  <sim>
    <description>mpbft-mj reusable rocket (visual model for the native-FDM stream)</description>
    <author>mpbft-mj, generated from assets/rocket.xml</author>
    <status>development</status>
    <aircraft-version>1</aircraft-version>
    <minimum-fg-version>2020.3</minimum-fg-version>
    <flight-model>null</flight-model>
    <model>
      <path>Aircraft/{AIRCRAFT}/Models/{AIRCRAFT}.xml</path>
    </model>
    <chase-distance-m type="double">{-6.0 * height:.1f}</chase-distance-m>
  </sim>
</PropertyList>
"""


def write_aircraft(scenario: Scenario, folder: Path, drawing: VehicleDrawing) -> dict[str, Path]:
    """Write the aircraft for ``scenario``'s vehicle (``drawing``: its compiled geometry,
    :func:`mpbft_mj.physics.model.vehicle_drawing`) under ``folder/mpbft-rocket/``."""
    from .. import files as out

    if isinstance(folder, str) and not folder.strip():
        raise OutputError("--out '': give the folder to write the aircraft into")
    root = Path(folder) / AIRCRAFT
    try:
        (root / "Models").mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise out.output_error(root / "Models", exc, "create") from None
    files = {
        "set": root / f"{AIRCRAFT}-set.xml",
        "model": root / "Models" / f"{AIRCRAFT}.xml",
        "mesh": root / "Models" / f"{AIRCRAFT}.ac",
    }
    out.write_text(files["set"], set_xml(scenario, drawing))
    out.write_text(files["model"], model_xml(scenario, drawing))
    out.write_text(files["mesh"], ac3d_text(drawing))
    return files
