"""Geometry builders of the procedural families: parameters (metres, radians) -> collision parts.

Every builder works in the object frame (z up, floor at z = 0, footprint centred on the origin, the
sitter facing +x, backrests / headboards toward -x) and only emits convex MuJoCo primitives, so the
collision shape is exactly the union of the parts and stays sit-able.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from typing import Any

from physhsi.scene.parts import Part, axis_angle_quat, box_part, cylinder_part

P = Mapping[str, Any]


def legs(style: str, half_x: float, half_y: float, top: float, width: float) -> list[Part]:
    """Returns leg parts from the floor up to height `top` under a (2 half_x) x (2 half_y) rectangle.

    style: four_square | four_round (legs inset at the corners), pedestal (column + floor disc),
    solid (one block filling the footprint).
    """
    h = top / 2.0
    if style == "solid":
        return [box_part((0, 0, h), (half_x, half_y, h), "base")]
    if style == "pedestal":
        r_base = 0.85 * min(half_x, half_y)
        return [
            cylinder_part((0, 0, 0.015), r_base, 0.015, "leg"),
            cylinder_part((0, 0, h), max(width, 0.03), h, "leg"),
        ]
    out = []
    ix, iy = half_x - width, half_y - width
    for sx in (1, -1):
        for sy in (1, -1):
            if style == "four_round":
                out.append(cylinder_part((sx * ix, sy * iy, h), width * 0.8, h, "leg"))
            else:
                out.append(box_part((sx * ix, sy * iy, h), (width * 0.7, width * 0.7, h), "leg"))
    return out


def backrest(x_base: float, z_base: float, half_y: float, height: float, thick: float, tilt: float) -> Part:
    """Returns a backrest slab rising from (x_base, z_base), leaning back (toward -x) by `tilt` rad."""
    # A rotation of -tilt about +y tips the slab's +z axis toward -x.
    cx = x_base - math.sin(tilt) * height / 2.0
    cz = z_base + math.cos(tilt) * height / 2.0
    quat = axis_angle_quat((0.0, 1.0, 0.0), -tilt)
    return box_part((cx, 0.0, cz), (thick / 2.0, half_y, height / 2.0), "back", quat)


def chair(p: P) -> list[Part]:
    """Regular chair: seat slab, optional leaning backrest, legs of the given style."""
    hx, hy, t = p["seat_depth"] / 2, p["seat_width"] / 2, p["seat_thick"]
    top = p["seat_height"] - t
    parts = [box_part((0, 0, top + t / 2), (hx, hy, t / 2), "seat")]
    parts += legs(p["leg_style"], hx, hy, top, p["leg_width"])
    if p["back_height"] > 0:
        parts.append(
            backrest(-hx + 0.015, p["seat_height"] - 0.01, hy, p["back_height"], 0.03, p["back_tilt"])
        )
    return parts


def armchair(p: P) -> list[Part]:
    """Armchair: cushioned seat on a base or legs, backrest and two armrests (at +-y)."""
    hx, hy, t = p["seat_depth"] / 2, p["seat_width"] / 2, p["cushion"]
    aw, seat = p["arm_width"], p["seat_height"]
    top = seat - t
    parts = [box_part((0, 0, top + t / 2), (hx, hy, t / 2), "seat")]
    parts += legs(p["leg_style"], hx, hy + aw, top, 0.04)
    parts.append(backrest(-hx - 0.05, top, hy + aw, p["back_height"] + t, 0.10, p["back_tilt"]))
    arm_top = seat + p["arm_height"]
    for s in (1, -1):
        parts.append(box_part((0, s * (hy + aw / 2), arm_top / 2), (hx, aw / 2, arm_top / 2), "arm"))
    return parts


def table(p: P) -> list[Part]:
    """Table: top slab on legs (four or pedestal); sat on like a high, wide seat."""
    hx, hy, t = p["top_depth"] / 2, p["top_width"] / 2, p["top_thick"]
    top = p["top_height"] - t
    parts = [box_part((0, 0, top + t / 2), (hx, hy, t / 2), "seat")]
    return parts + legs(p["leg_style"], hx, hy, top, p["leg_width"])


def stool(p: P) -> list[Part]:
    """Low or high stool: round or square top, legs; high stools get a foot-rest ring of four bars."""
    r, t, seat = p["top_radius"], p["top_thick"], p["seat_height"]
    top = seat - t
    if p["round_top"]:
        parts = [cylinder_part((0, 0, top + t / 2), r, t / 2, "seat")]
        half = r * 0.72  # legs inside the disc
    else:
        parts = [box_part((0, 0, top + t / 2), (r, r, t / 2), "seat")]
        half = r
    parts += legs(p["leg_style"], half, half, top, p["leg_width"])
    if p.get("footrest_height", 0.0) > 0 and p["leg_style"] != "solid":
        z = p["footrest_height"]
        for s in (1, -1):
            parts.append(box_part((s * (half - p["leg_width"]), 0, z), (0.012, half, 0.012), "bar"))
            parts.append(box_part((0, s * (half - p["leg_width"]), z), (half, 0.012, 0.012), "bar"))
    return parts


def sofa(p: P) -> list[Part]:
    """Sofa: solid base on short legs, seat cushions, thick back and two armrests; optional pillow."""
    hx, hy, t = p["seat_depth"] / 2, p["width"] / 2, p["cushion"]
    aw, seat, bt = p["arm_width"], p["seat_height"], p["back_thick"]
    leg_h, base_top = 0.06, seat - t
    total_hx = hx + bt / 2
    parts = legs("four_square", total_hx, hy + aw, leg_h, 0.04)
    cx = bt / 2  # seat cushions sit in front of the back
    parts.append(
        box_part((0, 0, (leg_h + base_top) / 2), (total_hx, hy + aw, (base_top - leg_h) / 2), "base")
    )
    # Cushions touch so the seat reads as one plateau for the lie targets.
    n = int(p["cushions"])
    w = hy / n
    for i in range(n):
        cy = -hy + w * (2 * i + 1)
        parts.append(box_part((cx, cy, base_top + t / 2), (hx, w, t / 2), "seat"))
    back_top = seat + p["back_height"]
    parts.append(
        box_part((-hx, 0, (base_top + back_top) / 2), (bt / 2, hy + aw, (back_top - base_top) / 2), "back")
    )
    arm_top = seat + p["arm_height"]
    for s in (1, -1):
        parts.append(
            box_part(
                (0, s * (hy + aw / 2), (base_top + arm_top) / 2),
                (total_hx, aw / 2, (arm_top - base_top) / 2),
                "arm",
            )
        )
    if p["pillow"] != "none":
        s = 1 if p["pillow"] == "left" else -1
        parts.append(box_part((cx, s * (hy - 0.2), seat + 0.06), (hx * 0.8, 0.18, 0.06), "pillow"))
    return parts


def bed(p: P) -> list[Part]:
    """Bed along x: frame/base, mattress, headboard at -x, optional footboard and pillow near the head."""
    hx, hy = p["length"] / 2, p["width"] / 2
    top, mt = p["mattress_top"], p["mattress_thick"]
    frame_top = top - mt
    parts = legs(p["leg_style"], hx, hy, frame_top, 0.05)
    parts.append(box_part((0, 0, frame_top + mt / 2), (hx - 0.01, hy - 0.01, mt / 2), "mattress"))
    if p["headboard"] > 0:
        hb_top = top + p["headboard"]
        parts.append(box_part((-hx - 0.03, 0, hb_top / 2), (0.03, hy, hb_top / 2), "headboard"))
    if p["footboard"] > 0:
        fb_top = top + p["footboard"]
        parts.append(box_part((hx + 0.03, 0, fb_top / 2), (0.03, hy, fb_top / 2), "footboard"))
    if p["pillow"]:
        parts.append(box_part((-hx + 0.25, 0, top + 0.05), (0.2, min(0.35, hy - 0.05), 0.05), "pillow"))
    return parts


def box(p: P) -> list[Part]:
    """Carry box of extents (size_x, size_y, size_z) resting on the floor."""
    half = (p["size_x"] / 2, p["size_y"] / 2, p["size_z"] / 2)
    return [box_part((0, 0, half[2]), half, "box")]
