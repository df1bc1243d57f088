"""Generate ``urdf/puma560_salisbury.urdf``: a Puma 560 (Corke's standard-DH model)
with a three-fingered Salisbury-style hand on its flange.

Build-time tool, not part of the runtime: the URDF it writes is committed, and a
test checks that the committed file equals this script's output.  Every number is
explained in ``urdf/README.md``.

Run: ``.venv/bin/python tools/make_urdf.py [OUT]``.
"""

from __future__ import annotations

import math
import sys
from pathlib import Path
from xml.sax.saxutils import quoteattr

PI = math.pi

# --- Puma 560, Corke's standard DH (d, a, alpha), theta = q -------------------------
DH_D = [0.67183, 0.0, 0.15005, 0.4318, 0.0, 0.0]
DH_A = [0.0, 0.4318, 0.0203, 0.0, 0.0, 0.0]
DH_ALPHA = [PI / 2, 0.0, -PI / 2, PI / 2, -PI / 2, 0.0]
ARM_LIMITS_DEG = [(-160, 160), (-45, 225), (-225, 45), (-110, 170), (-100, 100), (-266, 266)]
ARM_EFFORT = [97.6, 186.4, 89.4, 24.2, 20.1, 21.3]  # N m, Armstrong et al. peak torques
ARM_VELOCITY = [2.0, 2.0, 2.0, 4.0, 4.0, 4.0]  # rad/s
ARM_MASS = [13.0, 17.4, 4.8, 0.82, 0.34, 0.09]  # kg, Armstrong et al.; link 1 estimated

# --- Hand ----------------------------------------------------------------------------
HAND_MOUNT_LENGTH = 0.060  # wrist centre (DH frame 6) to palm base: Puma tool flange + adapter
HAND_MOUNT_RADIUS = 0.035
PALM_RADIUS = 0.050
PALM_LENGTH = 0.050
KNUCKLE_CIRCLE_RADIUS = 0.040  # first joints of the fingers lie on this circle
FINGER_AZIMUTH_DEG = {"left": 30.0, "right": -30.0, "thumb": 180.0}
LINK_1_LENGTH = 0.012  # joint 1 to joint 2, along joint 1's axis (palm z)
LINK_2_LENGTH = 0.055  # joint 2 to joint 3 (proximal phalanx)
LINK_3_LENGTH = 0.039  # joint 3 to fingertip centre; 0.039 / 0.055 = 0.709 ~ 1/sqrt(2)
FINGER_LINK_RADIUS = 0.009
FINGERTIP_RADIUS = 0.010
FINGER_LIMITS_DEG = [(-90, 90), (-90, 90), (-135, 135)]
FINGER_EFFORT = 5.0  # N m
FINGER_VELOCITY = 3.0  # rad/s
FINGERS = ("left", "right", "thumb")


def _f(x: float) -> str:
    """Format a number for the URDF: 10 significant digits, no -0."""
    s = f"{x:.10g}"
    return "0" if s in ("-0", "0") else s


def _vec(v) -> str:
    return " ".join(_f(x) for x in v)


def _origin(xyz=(0, 0, 0), rpy=(0, 0, 0)) -> str:
    return f'<origin xyz="{_vec(xyz)}" rpy="{_vec(rpy)}"/>'


def _cylinder_inertia(mass: float, radius: float, length: float) -> tuple[float, float, float]:
    ixx = mass * (3 * radius**2 + length**2) / 12.0
    return ixx, ixx, mass * radius**2 / 2.0


def _box_inertia(mass: float, size) -> tuple[float, float, float]:
    x, y, z = size
    return mass * (y * y + z * z) / 12, mass * (x * x + z * z) / 12, mass * (x * x + y * y) / 12


class Shape:
    """One primitive of a link: kind in {box, cylinder, sphere}, placed in the link frame."""

    def __init__(self, kind, dims, xyz=(0, 0, 0), rpy=(0, 0, 0)):
        self.kind, self.dims, self.xyz, self.rpy = kind, dims, xyz, rpy

    def geometry(self, grow: float = 0.0) -> str:
        if self.kind == "box":
            return f'<box size="{_vec([d + 2 * grow for d in self.dims])}"/>'
        if self.kind == "cylinder":
            r, length = self.dims
            return f'<cylinder radius="{_f(r + grow)}" length="{_f(length + 2 * grow)}"/>'
        return f'<sphere radius="{_f(self.dims[0] + grow)}"/>'

    def volume(self) -> float:
        if self.kind == "box":
            return self.dims[0] * self.dims[1] * self.dims[2]
        if self.kind == "cylinder":
            return PI * self.dims[0] ** 2 * self.dims[1]
        return 4.0 / 3.0 * PI * self.dims[0] ** 3


# Visual geometry is the collision geometry shrunk by this margin, so the collision
# primitives enclose the visual ones by construction (a test checks it anyway).
VISUAL_MARGIN = 0.002


def _link(name: str, shapes: list[Shape], mass: float, colour: str) -> str:
    lines = [f"  <link name={quoteattr(name)}>"]
    if shapes:
        # Inertial: the mass spread over the primitives by volume, about the
        # volume-weighted centre (principal axes approximated by the link frame).
        vols = [s.volume() for s in shapes]
        total = sum(vols)
        com = [sum(v * s.xyz[i] for v, s in zip(vols, shapes)) / total for i in range(3)]
        s0 = max(shapes, key=lambda s: s.volume())
        if s0.kind == "box":
            ixx, iyy, izz = _box_inertia(mass, s0.dims)
        elif s0.kind == "cylinder":
            ixx, iyy, izz = _cylinder_inertia(mass, *s0.dims)
        else:
            ixx = iyy = izz = 0.4 * mass * s0.dims[0] ** 2
        lines.append("    <inertial>")
        lines.append(f"      {_origin(com)}")
        lines.append(f'      <mass value="{_f(mass)}"/>')
        lines.append(
            f'      <inertia ixx="{_f(ixx)}" ixy="0" ixz="0" iyy="{_f(iyy)}" iyz="0" izz="{_f(izz)}"/>'
        )
        lines.append("    </inertial>")
    for s in shapes:
        lines.append("    <visual>")
        lines.append(f"      {_origin(s.xyz, s.rpy)}")
        lines.append(f"      <geometry>{s.geometry(-VISUAL_MARGIN)}</geometry>")
        lines.append(f'      <material name="{colour}"/>')
        lines.append("    </visual>")
    for s in shapes:
        lines.append("    <collision>")
        lines.append(f"      {_origin(s.xyz, s.rpy)}")
        lines.append(f"      <geometry>{s.geometry()}</geometry>")
        lines.append("    </collision>")
    lines.append("  </link>")
    return "\n".join(lines)


def _joint(name, kind, parent, child, xyz=(0, 0, 0), rpy=(0, 0, 0), axis=None, limit=None,
           effort=0.0, velocity=0.0) -> str:
    lines = [f"  <joint name={quoteattr(name)} type={quoteattr(kind)}>"]
    lines.append(f'    <parent link="{parent}"/>')
    lines.append(f'    <child link="{child}"/>')
    lines.append(f"    {_origin(xyz, rpy)}")
    if axis is not None:
        lines.append(f'    <axis xyz="{_vec(axis)}"/>')
    if limit is not None:
        lo, hi = (math.radians(v) for v in limit)
        lines.append(
            f'    <limit lower="{_f(lo)}" upper="{_f(hi)}" effort="{_f(effort)}" velocity="{_f(velocity)}"/>'
        )
    lines.append("  </joint>")
    return "\n".join(lines)


ROT_Y_90 = (0.0, PI / 2, 0.0)  # a URDF cylinder's axis is z; this turns it onto x
ROT_X_90 = (PI / 2, 0.0, 0.0)  # ... and this onto -y


def arm_shapes() -> dict[str, list[Shape]]:
    """Collision primitives of the arm, in each URDF link frame.

    URDF link_k's frame is DH frame k-1 turned by q_k about its z axis, so joint k
    is its z axis and DH frame k sits at Tz(d_k) Tx(a_k) Rx(alpha_k) in it.
    Dimensions follow the Puma 560's published outline (Unimation manual): a
    0.2 m pedestal column, a 0.2 m shoulder housing, a 0.15 m thick upper arm
    and a 0.1 m forearm.
    """
    return {
        "base_link": [Shape("cylinder", (0.10, 0.50), (0, 0, 0.25))],
        "link_1": [
            Shape("cylinder", (0.09, 0.17), (0, 0, 0.585)),
            Shape("cylinder", (0.09, 0.20), (0, -0.02, DH_D[0]), ROT_X_90),
        ],
        "link_2": [
            Shape("box", (0.60, 0.16, 0.10), (0.2159, 0, 0.09)),
            Shape("cylinder", (0.09, 0.12), (0, 0, 0.06)),
        ],
        "link_3": [
            Shape("cylinder", (0.065, 0.14), (DH_A[2], 0, 0.13)),
            Shape("cylinder", (0.05, 0.33), (DH_A[2], 0.17, DH_D[2]), (-PI / 2, 0, 0)),
        ],
        "link_4": [Shape("cylinder", (0.045, 0.06), (0, 0, 0.375))],
        "link_5": [Shape("sphere", (0.045,))],
        "link_6": [Shape("cylinder", (0.03, 0.02), (0, 0, 0.01))],
    }


def knuckle_xyz(finger: str) -> tuple[float, float, float]:
    """Joint 1 of ``finger`` in the palm frame (palm frame = flange frame), m."""
    az = math.radians(FINGER_AZIMUTH_DEG[finger])
    top = HAND_MOUNT_LENGTH + PALM_LENGTH
    return (KNUCKLE_CIRCLE_RADIUS * math.cos(az), KNUCKLE_CIRCLE_RADIUS * math.sin(az), top)


def build() -> str:
    out = ['<?xml version="1.0"?>',
           "<!-- Generated by tools/make_urdf.py; numbers explained in urdf/README.md. -->",
           '<robot name="puma560_salisbury">',
           '  <material name="grey"><color rgba="0.7 0.7 0.72 1"/></material>',
           '  <material name="blue"><color rgba="0.25 0.4 0.75 1"/></material>',
           '  <material name="dark"><color rgba="0.2 0.2 0.22 1"/></material>',
           '  <material name="tip"><color rgba="0.85 0.55 0.2 1"/></material>']
    shapes = arm_shapes()
    out.append(_link("base_link", shapes["base_link"], 30.0, "grey"))
    parent = "base_link"
    for k in range(6):
        name = f"link_{k + 1}"
        out.append(_link(name, shapes[name], ARM_MASS[k], "blue" if k < 3 else "grey"))
        if k == 0:
            xyz, rpy = (0, 0, 0), (0, 0, 0)
        else:
            xyz, rpy = (DH_A[k - 1], 0, DH_D[k - 1]), (DH_ALPHA[k - 1], 0, 0)
        out.append(_joint(f"joint_{k + 1}", "revolute", parent, name, xyz, rpy, (0, 0, 1),
                          ARM_LIMITS_DEG[k], ARM_EFFORT[k], ARM_VELOCITY[k]))
        parent = name
    # flange = DH frame 6.
    out.append('  <link name="flange"/>')
    out.append(_joint("flange_fixed", "fixed", "link_6", "flange",
                      (DH_A[5], 0, DH_D[5]), (DH_ALPHA[5], 0, 0)))
    palm_shapes = [
        Shape("cylinder", (HAND_MOUNT_RADIUS, HAND_MOUNT_LENGTH), (0, 0, HAND_MOUNT_LENGTH / 2)),
        Shape("cylinder", (PALM_RADIUS, PALM_LENGTH), (0, 0, HAND_MOUNT_LENGTH + PALM_LENGTH / 2)),
    ]
    out.append(_link("palm", palm_shapes, 0.8, "dark"))
    out.append(_joint("palm_fixed", "fixed", "flange", "palm"))
    for finger in FINGERS:
        az = math.radians(FINGER_AZIMUTH_DEG[finger])
        # Finger base frame: z = palm z, x radially inward, so joints 2 and 3
        # (axis y) bend the finger towards the palm axis for positive angles.
        yaw = az + PI
        l1, l2, l3 = f"{finger}_link_1", f"{finger}_link_2", f"{finger}_link_3"
        out.append(_link(l1, [Shape("cylinder", (FINGER_LINK_RADIUS, LINK_1_LENGTH),
                                    (0, 0, LINK_1_LENGTH / 2))], 0.03, "grey"))
        out.append(_joint(f"{finger}_joint_1", "revolute", "palm", l1, knuckle_xyz(finger),
                          (0, 0, yaw), (0, 0, 1), FINGER_LIMITS_DEG[0], FINGER_EFFORT, FINGER_VELOCITY))
        out.append(_link(l2, [Shape("cylinder", (FINGER_LINK_RADIUS, LINK_2_LENGTH),
                                    (0, 0, LINK_2_LENGTH / 2))], 0.05, "grey"))
        out.append(_joint(f"{finger}_joint_2", "revolute", l1, l2, (0, 0, LINK_1_LENGTH), (0, 0, 0),
                          (0, 1, 0), FINGER_LIMITS_DEG[1], FINGER_EFFORT, FINGER_VELOCITY))
        # Link 3's cylinder stops one fingertip radius short of the fingertip centre;
        # the hemispherical tip is the sphere of the fingertip link.
        out.append(_link(l3, [Shape("cylinder", (FINGER_LINK_RADIUS, LINK_3_LENGTH),
                                    (0, 0, LINK_3_LENGTH / 2))], 0.03, "grey"))
        out.append(_joint(f"{finger}_joint_3", "revolute", l2, l3, (0, 0, LINK_2_LENGTH), (0, 0, 0),
                          (0, 1, 0), FINGER_LIMITS_DEG[2], FINGER_EFFORT, FINGER_VELOCITY))
        out.append(_link(f"{finger}_fingertip", [Shape("sphere", (FINGERTIP_RADIUS,))], 0.01, "tip"))
        out.append(_joint(f"{finger}_fingertip_fixed", "fixed", l3, f"{finger}_fingertip",
                          (0, 0, LINK_3_LENGTH)))
    out.append("</robot>")
    return "\n".join(out) + "\n"


def main() -> None:
    target = Path(sys.argv[1]) if len(sys.argv) > 1 else Path(__file__).resolve().parents[1] / "urdf" / "puma560_salisbury.urdf"
    target.write_text(build())
    print(f"wrote {target}")


if __name__ == "__main__":
    main()
