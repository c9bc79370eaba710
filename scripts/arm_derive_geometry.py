#!/usr/bin/env python3
"""Derive solver/data/arm.json from the upstream geometry (re-runnable).

Reads solver/data/upstream/{arm_geometry.json, paper_tables.json, segment_params.json}
(copies of the published data, with their sources and licences in its README)
and writes solver/data/arm.json: the right arm of Östh et al. (2012) in the docs/model.md §2
global frame, in the driving posture of docs/model.md §7, with the 12 muscle elements of
Table 1 calibrated as described in docs/arm-model.md.

Usage:  .venv/bin/python scripts/arm_derive_geometry.py [--check]
  --check  recompute and fail (exit 1) if solver/data/arm.json differs.

Why a script: every change from the upstream model is a rule here, applied to the
upstream numbers, so the derivation can be audited and re-run when the upstream data
or the targets change. What is solved for, and nothing else:
  (a) per element, how far its origin (or insertion) moves along the direction its
      rule names, so that the 88° element length equals Table 1's (`solve_origin`);
  (b) one number for the flexor group, the distal shift of the flexor insertions that
      makes M_f(100°) = 68.8 N m (`calibrate_flexor_offset`);
  (c) two numbers for the extensor group, the shift of the base of the triceps' 20 mm
      rigid extension from MoBL's olecranon point towards the olecranon tip, split into
      a component towards the ulna's long axis (which sets the peak angle: the peak of
      M_e at 90°) and one proximally along the ulna (which sets the magnitude:
      M_e(90°) = 38.6 N m) (`calibrate_triceps_base`).
The flexion peak angle and all curve shapes are not fitted; the Rust tests
(solver/tests/arm_calibration.rs) check them against the paper.
"""
import json
import math
import sys
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
UPSTREAM = ROOT / "solver" / "data" / "upstream"
OUT = ROOT / "solver" / "data" / "arm.json"

GEOM = json.loads((UPSTREAM / "arm_geometry.json").read_text())
TABLES = json.loads((UPSTREAM / "paper_tables.json").read_text())
SEGMENTS = json.loads((UPSTREAM / "segment_params.json").read_text())
MOBL = GEOM["models"]["MoBL_ARMS_41"]

# ---------------------------------------------------------------- posture (docs/model.md §7)
# MoBL's default shoulder is elevation 30° in the plane of elevation 90° (pure
# flexion), which with MoBL's scapula leaves the humerus 4° adducted. docs/model.md §7 asks
# for ~30° flexion, slightly abducted: a plane of elevation of 70° gives 30.0°
# flexion and 7.0° abduction of the humerus axis (computed and written to the file).
POSTURE = {
    "elv_angle_deg": 70.0,
    "shoulder_elv_deg": 30.0,
    "shoulder_rot_deg": 0.0,
    "pro_sup_deg": 0.0,  # MoBL's zero: forearm neutral
    "wrist_deg": 0.0,  # deviation and flexion 0
}
THETA0_DEG = TABLES["elbow_revolute_joint"]["initial_flexion_deg"]  # 88
TRICEPS_EXTENSION_M = 0.020  # docs/model.md §6: insertions 20 mm behind the olecranon
# Calibrated (`calibrate_triceps_base`): where the base of that extension sits, as a
# shift of MoBL's olecranon point (TRI·-P5) in the flexion plane of the ulna.
TRICEPS_BASE_ANTERIOR_M = 0.0  # towards the ulna's long axis (forearm frame, ⟂ the ulna)
TRICEPS_BASE_PROXIMAL_M = 0.0  # proximally along the ulna

# OpenSim (x anterior, y up, z right) -> docs/model.md §2 (x anterior, y left, z up).
C = np.array([[1.0, 0.0, 0.0], [0.0, 0.0, -1.0], [0.0, 1.0, 0.0]])


def rot(axis, q):
    """Rotation matrix about a (normalised) axis by q (Rodrigues)."""
    a = np.asarray(axis, float)
    a = a / np.linalg.norm(a)
    k = np.array([[0, -a[2], a[1]], [a[2], 0, -a[0]], [-a[1], a[0], 0]])
    return np.eye(3) + math.sin(q) * k + (1 - math.cos(q)) * k @ k


def natural_spline(xs, ys, x):
    """Natural cubic spline through the knots (OpenSim's SimmSpline for the 2-3
    knot functions used here; with 2 knots it is the straight line)."""
    xs = np.asarray(xs, float)
    ys = np.asarray(ys, float)
    n = len(xs)
    if n == 2:
        return float(np.interp(x, xs, ys))
    h = np.diff(xs)
    a = np.zeros((n, n))
    b = np.zeros(n)
    a[0, 0] = a[-1, -1] = 1.0
    for i in range(1, n - 1):
        a[i, i - 1] = h[i - 1]
        a[i, i] = 2 * (h[i - 1] + h[i])
        a[i, i + 1] = h[i]
        b[i] = 6 * ((ys[i + 1] - ys[i]) / h[i] - (ys[i] - ys[i - 1]) / h[i - 1])
    m = np.linalg.solve(a, b)
    i = int(np.clip(np.searchsorted(xs, x) - 1, 0, n - 2))
    t = x - xs[i]
    return float(ys[i] + ((ys[i + 1] - ys[i]) / h[i] - h[i] * (2 * m[i] + m[i + 1]) / 6) * t
                 + m[i] / 2 * t * t + (m[i + 1] - m[i]) / (6 * h[i]) * t ** 3)


def func(f, q):
    t = f["type"]
    if t == "Constant":
        return f["value"]
    if t == "LinearFunction":
        return f["coefficients"][0] * q + f["coefficients"][1]
    if t == "PiecewiseLinearFunction":
        return float(np.interp(q, f["x"], f["y"]))
    if t == "SimmSpline":
        return natural_spline(f["x"], f["y"], q)
    raise ValueError(f"unsupported function {t}")


def coordinates(elbow_flexion_rad):
    p = POSTURE
    return {
        "elv_angle": math.radians(p["elv_angle_deg"]),
        # MoBL couples shoulder1_r2 = -elv_angle (the Holzbaur y-x-y sequence).
        "shoulder1_r2": -math.radians(p["elv_angle_deg"]),
        "shoulder_elv": math.radians(p["shoulder_elv_deg"]),
        "shoulder_rot": math.radians(p["shoulder_rot_deg"]),
        "elbow_flexion": elbow_flexion_rad,
        "pro_sup": math.radians(p["pro_sup_deg"]),
        "deviation": math.radians(p["wrist_deg"]),
        "flexion": math.radians(p["wrist_deg"]),
    }


def body_poses(coords):
    """Pose (R, t) of every MoBL body in the thorax frame. CustomJoint rotations are
    body-fixed in sequence (Simbody FunctionBased mobiliser); translations are all
    constant zero in this model (asserted)."""
    poses = {"thorax": (np.eye(3), np.zeros(3))}
    pending = {k: v for k, v in MOBL["joints"].items() if k != "groundthorax"}
    while pending:
        progressed = False
        for name, j in list(pending.items()):
            fr = j["frames"]
            pf, cf = fr[j["socket_parent_frame"]], fr[j["socket_child_frame"]]
            parent, child = pf["attached_to_body"], cf["attached_to_body"]
            if parent not in poses:
                continue
            assert not any(cf["translation_m"]) and not any(cf["orientation_xyz_body_fixed_rad"])
            assert not any(pf["orientation_xyz_body_fixed_rad"])
            rp, tp = poses[parent]
            r = np.eye(3)
            for st in j["spatial_transform"][:3]:
                q = [coords.get(c, j["coordinates"][c]["default_value"]) for c in st["coordinates"]]
                r = r @ rot(st["axis"], func(st["function"], q[0] if q else 0.0))
            for st in j["spatial_transform"][3:]:
                assert st["function"]["type"] == "Constant" and st["function"]["value"] == 0
            poses[child] = (rp @ r, tp + rp @ np.asarray(pf["translation_m"], float))
            del pending[name]
            progressed = True
        assert progressed, "joint tree not connected"
    return poses


def to_global(poses, body, p):
    r, t = poses[body]
    return C @ (t + r @ np.asarray(p, float))


ELBOW = MOBL["joints"]["elbow"]
ELBOW_POINT_HUM = ELBOW["frames"]["humerus_offset"]["translation_m"]
ELBOW_AXIS_HUM = ELBOW["spatial_transform"][0]["axis"]
WRIST_POINT_RAD = MOBL["joints"]["radiocarpal"]["frames"]["radius_offset"]["translation_m"]

LOWER_BONES = {"ulna", "radius", "proximal_row", "hand"}
UPPER_BONES = {"thorax", "clavicle", "scapula", "humerus"}


def landmarks(q):
    p = body_poses(coordinates(q))
    shoulder = to_global(p, "humerus", [0, 0, 0])  # MoBL humerus origin: GH centre
    elbow = to_global(p, "humerus", ELBOW_POINT_HUM)
    wrist = to_global(p, "radius", WRIST_POINT_RAD)
    n = C @ p["humerus"][0] @ np.asarray(ELBOW_AXIS_HUM, float)
    return shoulder, elbow, wrist, n / np.linalg.norm(n)


def projected_flexion(shoulder, elbow, wrist, n):
    """docs/model.md §2 θ: angle between humerus axis (shoulder→elbow) and forearm axis
    (elbow→wrist), measured in the flexion plane (both projected ⟂ the axis), so that
    it changes one-to-one with the rotation about the axis; positive = flexion."""
    h = elbow - shoulder
    f = wrist - elbow
    hp, fp = h - n * (n @ h), f - n * (n @ f)
    return math.atan2(n @ np.cross(hp, fp), hp @ fp)


# θ = q + offset: measure the offset at q = 0 (MoBL's zero is not geometrically straight).
_s, _e, _w, _n = landmarks(0.0)
THETA_OFFSET = projected_flexion(_s, _e, _w, _n)
Q_REF = math.radians(THETA0_DEG) - THETA_OFFSET
POSES = body_poses(coordinates(Q_REF))
SHOULDER, ELBOW_C, WRIST, AXIS = landmarks(Q_REF)
assert abs(projected_flexion(SHOULDER, ELBOW_C, WRIST, AXIS) - math.radians(THETA0_DEG)) < 1e-12


def rotate_lower(p, dtheta):
    """A lower-arm point given at θ0, moved to θ0 + dtheta (rotation about the axis)."""
    return ELBOW_C + rot(AXIS, dtheta) @ (np.asarray(p) - ELBOW_C)


# ---------------------------------------------------------------- muscles
def upstream_points(muscle):
    """Active path points of a MoBL muscle at the driving posture (global, θ0),
    with their bone. ConditionalPathPoints are kept if active at θ0 / neutral
    forearm (BRA-P2/P3 are active only below 46.6° of flexion: dropped)."""
    coords = coordinates(Q_REF)
    out = []
    dropped = []
    for p in MOBL["muscles"][muscle]["path_points"]:
        if p["type"] == "ConditionalPathPoint":
            c = p["active_when_coordinate"].split("/")[-1]
            lo, hi = p["active_range"]
            if not lo <= coords[c] <= hi:
                dropped.append(p["name"])
                continue
        if p["type"] == "MovingPathPoint":
            q = coords["pro_sup"]
            loc = [func(p[k + "_location_function_m"], q) for k in "xyz"]
        else:
            loc = p["location_m"]
        name = p["name"] if p["name"] != "default" else f"{muscle}-moving(radius)"
        out.append({"label": name, "bone": p["body"], "position": to_global(POSES, p["body"], loc)})
    return out, dropped


# Table 1 element -> upstream muscle and the rule that brings its 88° length to
# Table 1's (the paper's subject is not MoBL's; Table 1's lengths and l_opt are kept).
#  origin_path:    the origin slides along the part of the upstream path that is fixed
#                  to scapula/humerus (distally when shortening, dropping via points it
#                  passes; proximally beyond the origin along the first segment when
#                  lengthening). The elbow moment arm is unchanged at every angle: only
#                  a constant length on the fixed upper arm is removed or added.
#  insertion_path: the insertion slides along the part of the path fixed to the rigid
#                  lower arm, towards the elbow; likewise neutral for the moment arm
#                  (muscles with two or more lower-arm points: BRD, PT, ECRL).
#  origin_shaft:   the origin moves along the humeral shaft axis (shoulder→elbow) —
#                  used where the origin is an area along the humerus and the path has
#                  no fixed part to slide along (brachialis: one upstream muscle, two
#                  elements of different lengths) or the first segment does not run
#                  along the bone (triceps lateral / medial heads when lengthened).
ELEMENTS = [
    ("biceps_long", "BIClong", "origin_path"),
    ("biceps_short", "BICshort", "origin_path"),
    ("brachialis_1", "BRA", "origin_shaft"),
    ("brachialis_2", "BRA", "origin_shaft"),
    ("brachioradialis", "BRD", "insertion_path"),
    ("pronator_teres", "PT", "insertion_path"),
    ("ext_carpi_rad_long", "ECRL", "insertion_path"),
    ("triceps_long", "TRIlong", "origin_path"),
    ("triceps_lateral", "TRIlat", "origin_shaft"),
    ("triceps_medial_1", "TRImed", "origin_shaft"),
    ("triceps_medial_2", "TRImed", "origin_path"),
    ("triceps_medial_3", "TRImed", "origin_path"),
]


def is_lower(bone):
    return bone in LOWER_BONES


def path_length(points):
    points = [p["position"] if isinstance(p, dict) else p for p in points]
    return sum(np.linalg.norm(b - a) for a, b in zip(points, points[1:]))


def path_at(points, theta):
    d = theta - math.radians(THETA0_DEG)
    return [rotate_lower(p["position"], d) if is_lower(p["bone"]) else p["position"] for p in points]


def slide_origin(points, s):
    """Origin moved by s along the path (s < 0: distally along the fixed part; s > 0:
    proximally, beyond the origin along the first segment's direction)."""
    pts = [dict(p) for p in points]
    if s >= 0:
        a, b = pts[0]["position"], pts[1]["position"]
        u = (a - b) / np.linalg.norm(a - b)
        pts[0]["position"] = a + s * u
        return pts, []
    rest = -s
    dropped = []
    while True:
        a, b = pts[0]["position"], pts[1]["position"]
        if is_lower(pts[1]["bone"]) != is_lower(pts[0]["bone"]):
            raise ValueError("slide would enter the segment that crosses the elbow")
        seg = np.linalg.norm(b - a)
        if rest < seg:
            pts[0]["position"] = a + rest * (b - a) / seg
            return pts, dropped
        rest -= seg
        dropped.append(pts[1]["label"])
        pts = [dict(pts[0], position=b)] + pts[2:]


def slide_insertion(points, s):
    """Insertion moved by -s along the lower-arm part of the path towards the elbow
    (s < 0 shortens); lengthening beyond the insertion is not used."""
    if s > 0:
        raise ValueError("insertion_path only shortens")
    rev, dropped = slide_origin(list(reversed(points)), s)
    return list(reversed(rev)), dropped


def shaft_origin(points, s):
    """Origin moved by s along the humeral shaft (s > 0 proximally)."""
    u = (SHOULDER - ELBOW_C) / np.linalg.norm(SHOULDER - ELBOW_C)
    pts = [dict(p) for p in points]
    pts[0]["position"] = pts[0]["position"] + s * u
    return pts, []


MOVES = {"origin_path": slide_origin, "insertion_path": slide_insertion, "origin_shaft": shaft_origin}


def solve_origin(points, rule, target):
    """The move s of `rule` that gives the target length (bisection)."""
    move = MOVES[rule]
    f = lambda s: path_length(move(points, s)[0]) - target  # noqa: E731
    # Bracket on the side the length must go (the length is not monotone over a
    # long shaft move: it has a minimum near the point closest to the insertion);
    # a shaft move stays within 60 mm distally / 100 mm proximally, and a slide
    # cannot go past the fixed part of the path.
    lo, hi = {"origin_shaft": (-0.06, 0.10), "origin_path": (-0.15, 0.12), "insertion_path": (-0.15, 0.0)}[rule]
    if f(0.0) < 0:
        lo = 0.0
    else:
        hi = 0.0
    while True:
        try:
            flo = f(lo)
            break
        except ValueError:
            lo *= 0.99
    fhi = f(hi)
    if flo * fhi > 0:
        raise ValueError(f"cannot reach the target length {target} with rule {rule}")
    for _ in range(200):
        mid = 0.5 * (lo + hi)
        fm = f(mid)
        if (fm > 0) == (fhi > 0):
            hi, fhi = mid, fm
        else:
            lo, flo = mid, fm
    s = 0.5 * (lo + hi)
    pts, dropped = move(points, s)
    return s, pts, dropped


def posterior_direction():
    """Unit vector ⟂ the humerus axis and ⟂ the flexion axis, pointing posteriorly
    (global −x side), in the driving posture."""
    h = (SHOULDER - ELBOW_C) / np.linalg.norm(SHOULDER - ELBOW_C)
    u = np.cross(AXIS, h)
    u = u - AXIS * (AXIS @ u)
    u /= np.linalg.norm(u)
    return u if u[0] < 0 else -u


def anterior_in_forearm():
    """Unit vector ⟂ the forearm axis and ⟂ the flexion axis, towards the flexor
    (anterior) side of the forearm; fixed to the lower arm (given at θ0). At 88° it
    points up the humerus: from the posterior surface of the olecranon towards the
    ulna's long axis, on which the olecranon tip lies."""
    u = np.cross(AXIS, distal_along_forearm())
    u = u - AXIS * (AXIS @ u)
    u /= np.linalg.norm(u)
    h = SHOULDER - ELBOW_C
    return u if u @ h > 0 else -u


def triceps_base_shift():
    """CALIBRATED shift of the base of the rigid extension, from MoBL's olecranon point
    (TRI·-P5, on the posterior surface of the olecranon, 21 mm distal of the axis at
    90°) towards the olecranon tip: the triceps tendon wraps over the olecranon when
    the elbow flexes (MoBL's TRI cylinder), so the effective insertion of a straight
    element is where the tendon leaves the bone, near the tip, at about the axis level
    at 90°. Fixed to the ulna."""
    return TRICEPS_BASE_ANTERIOR_M * anterior_in_forearm() - TRICEPS_BASE_PROXIMAL_M * distal_along_forearm()


def triceps_extension(points):
    """docs/model.md §6: the insertion sits 20 mm behind the olecranon — the paper's rigid
    extension, fixed to the ulna, which lengthens the lever arm. "Behind" is taken in
    the 88° posture: posterior, ⟂ the humerus (the triceps' line of action) and ⟂ the
    flexion axis, the direction in which an offset lengthens the lever arm most. Its
    base is MoBL's olecranon point moved towards the olecranon tip
    (`triceps_base_shift`, calibrated)."""
    pts = [dict(p) for p in points]
    base = pts[-1]["position"] + triceps_base_shift()
    pts[-1] = dict(pts[-1], position=base + TRICEPS_EXTENSION_M * posterior_direction(),
                   label=pts[-1]["label"] + " at the olecranon tip +20 mm extension")
    return pts


# MoBL's triceps paths run P3 (posterior mid-humerus) -> P4 (posterior distal humerus)
# -> (TRI wrap cylinder) -> P5 (olecranon). A via point on the bone is a contact: it
# belongs in a straight-line path only where the line would otherwise pass through the
# bone. With the 20 mm extension the line from P3 to the insertion passes behind P4
# (P4 on the axis side) from 50° to 140° (every angle of simulations 5-25 and the
# passive flexion of 1 and 3), so P4 is dropped (`via_point_out_of_contact`). A
# fixed via point would hold the line on the bone at every angle, also where the
# tendon lifts off it; the FE element has no conditional via points. Below the angle
# `via_point_contact_below_deg` returns (only the passive extension of simulations 2
# and 4, at minimum activation, goes there) the straight line passes in front of P4,
# through the posterior distal humerus, where the tendon would wrap over the bone;
# this is recorded in `changes`. MoBL's TRI cylinder is reported, not used: above the
# angle `tri_wrap_contact_deg` returns, OpenSim would wrap the tendon over it, which a
# straight element (like the paper's) does not do.
TRI_WRAP = MOBL["wrap_objects_used_by_these_muscles"]["TRI"]
PASSIVE_RANGE_DEG = (25.0, 140.0)  # docs/model.md §7, simulations 1-4
CONTACT_CHECK_RANGE_DEG = (50.0, 140.0)  # docs/model.md §7: sims 5-25 (50°…130°) and the passive flexion to 140°


def via_point_depth(points, k, deg):
    """Signed distance (m) by which path point k lies on the far side of the straight
    line from point k−1 to point k+1, away from the elbow axis (> 0: the line passes
    between the point and the axis, i.e. through the bone the point sits on)."""
    pos = path_at(points, math.radians(deg))
    a, p, b = pos[k - 1], pos[k], pos[k + 1]
    u = (b - a) - AXIS * (AXIS @ (b - a))
    n = np.cross(AXIS, u / np.linalg.norm(u))
    dp, de = n @ (p - a), n @ (ELBOW_C - a)
    return dp if de < 0 else -dp


def via_point_out_of_contact(points, k):
    """True if path point k lies on the elbow-axis side of the straight line from
    point k−1 to point k+1 at every θ of CONTACT_CHECK_RANGE_DEG (checked every 0.5°)."""
    for deg in np.arange(CONTACT_CHECK_RANGE_DEG[0], CONTACT_CHECK_RANGE_DEG[1] + 0.25, 0.5):
        if via_point_depth(points, k, deg) >= 0:
            return False
    return True


def via_point_contact_below_deg(points, k):
    """The highest θ (0.5° steps) of the passive range at which the straight line
    passes through path point k's bone, or None."""
    hits = [deg for deg in np.arange(PASSIVE_RANGE_DEG[0], PASSIVE_RANGE_DEG[1] + 0.25, 0.5)
            if via_point_depth(points, k, deg) >= 0]
    return float(max(hits)) if hits else None


def xyz_body_fixed(angles):
    """OpenSim's body-fixed X-Y-Z rotation (wrap object orientation in its body)."""
    return rot([1, 0, 0], angles[0]) @ rot([0, 1, 0], angles[1]) @ rot([0, 0, 1], angles[2])


def tri_cylinder():
    """MoBL's TRI wrap cylinder in the global frame: centre, unit axis, radius."""
    r_body, _ = POSES[TRI_WRAP["body"]]
    centre = to_global(POSES, TRI_WRAP["body"], TRI_WRAP["translation_m"])
    axis = C @ r_body @ xyz_body_fixed(TRI_WRAP["xyz_body_rotation_rad"]) @ np.array([0.0, 0.0, 1.0])
    return centre, axis / np.linalg.norm(axis), TRI_WRAP["radius_m"]


def segment_distance_to_line(a, b, centre, axis):
    """Distance from the line (centre, axis) to the segment a-b (both projected onto
    the plane ⟂ the line, which is exact for an infinite cylinder)."""
    pa = (a - centre) - axis * (axis @ (a - centre))
    pb = (b - centre) - axis * (axis @ (b - centre))
    d = pb - pa
    t = np.clip(-(pa @ d) / (d @ d), 0.0, 1.0)
    return np.linalg.norm(pa + t * d)


def tri_wrap_contact_deg(points):
    """First θ (0.5° steps over the passive range) at which the segment crossing the
    elbow enters MoBL's TRI cylinder, or None."""
    centre, axis, radius = tri_cylinder()
    for deg in np.arange(PASSIVE_RANGE_DEG[0], PASSIVE_RANGE_DEG[1] + 0.25, 0.5):
        pos = path_at(points, math.radians(deg))
        if segment_distance_to_line(pos[-2], pos[-1], centre, axis) <= radius:
            return float(deg)
    return None


TABLE1 = {r[0]: dict(zip(TABLES["muscles"]["columns"], r)) for r in TABLES["muscles"]["rows"]}

FLEXOR_OFFSET_M = 0.0


def distal_along_forearm():
    """Unit vector along the forearm axis (elbow→wrist), taken ⟂ the flexion axis."""
    f = WRIST - ELBOW_C
    f = f - AXIS * (AXIS @ f)
    return f / np.linalg.norm(f)


def flexor_offset(points, d):
    pts = [dict(p) for p in points]
    i = next(k for k, p in enumerate(pts) if is_lower(p["bone"]))
    pts[i] = dict(pts[i], position=pts[i]["position"] + d * distal_along_forearm(),
                  label=pts[i]["label"] + f" +{d * 1000:.1f} mm distal")
    return pts


def build_elements(group=None):
    elements = []
    for name, up, rule in ELEMENTS:
        row = TABLE1[name]
        if group is not None and row["group"] != group:
            continue
        pts, dropped = upstream_points(up)
        raw_len = path_length(pts)
        changes = [f"ConditionalPathPoint {d} dropped (inactive at 88°)" for d in dropped]
        if row["group"] == "extensor":
            pts = triceps_extension(pts)
            changes.append(f"insertion: MoBL's olecranon point moved towards the olecranon tip, "
                           f"{TRICEPS_BASE_ANTERIOR_M * 1000:.2f} mm towards the ulna's long axis and "
                           f"{TRICEPS_BASE_PROXIMAL_M * 1000:.2f} mm proximally along the ulna (calibration of the "
                           "extension capacity: effective insertion of the tendon that wraps over the olecranon), "
                           f"then {TRICEPS_EXTENSION_M * 1000:.1f} mm posteriorly (⟂ humerus, in the flexion plane, "
                           "at 88°): docs/model.md §6 rigid extension")
            k = next((i for i, p in enumerate(pts) if p["label"].endswith("-P4")), None)
            if k is not None and k == len(pts) - 2 and via_point_out_of_contact(pts, k):
                below = via_point_contact_below_deg(pts, k)
                note = "" if below is None else (
                    f"; up to {below:.1f}° the line passes in front of it, through the posterior distal "
                    f"humerus ({via_point_depth(pts, k, PASSIVE_RANGE_DEG[0]) * 1000:.1f} mm at "
                    f"{PASSIVE_RANGE_DEG[0]:.0f}°), where the tendon would wrap over the bone and the straight "
                    "element does not")
                changes.append(f"via point {pts[k]['label']} dropped: with the extension the line from "
                               f"{pts[k - 1]['label']} to the insertion passes behind it (no bone contact) from "
                               f"{CONTACT_CHECK_RANGE_DEG[0]:.0f}° to {CONTACT_CHECK_RANGE_DEG[1]:.0f}°{note}")
                pts = pts[:k] + pts[k + 1:]
            contact = tri_wrap_contact_deg(pts)
            if contact is not None:
                changes.append(f"above {contact:.1f}° the line enters MoBL's TRI wrap cylinder (OpenSim would "
                               "wrap there; the straight element does not)")
        elif FLEXOR_OFFSET_M:
            pts = flexor_offset(pts, FLEXOR_OFFSET_M)
            changes.append(f"first lower-arm point moved {FLEXOR_OFFSET_M * 1000:.1f} mm distally "
                           "along the forearm axis: calibration of the flexion capacity")
        upstream_len = path_length(pts)
        s, pts2, dropped2 = solve_origin(pts, rule, row["element_length_mm"] / 1000)
        end = -1 if rule == "insertion_path" else 0
        moved = np.linalg.norm(pts2[end]["position"] - pts[end]["position"])
        how = {"origin_path": ("origin", "distally along the upstream path" if s < 0 else
                               "proximally along the first segment"),
               "insertion_path": ("insertion", "towards the elbow along the lower-arm part of the path"),
               "origin_shaft": ("origin", "along the humeral shaft " + ("proximally" if s > 0 else "distally"))}[rule]
        changes.append(f"{how[0]} moved {abs(s) * 1000:.1f} mm {how[1]} (straight-line shift {moved * 1000:.1f} mm) "
                       f"so that the 88° length {upstream_len * 1000:.1f} mm (upstream path {raw_len * 1000:.1f} mm) "
                       f"becomes Table 1's {row['element_length_mm']} mm")
        for d in dropped2:
            changes.append(f"path point {d} dropped (the {how[0]} slid past it)")
        if abs(s) > 1e-9:
            pts2[end] = dict(pts2[end], label=pts2[end]["label"] + " (moved)")
        elements.append({"name": name, "upstream": up, "group": row["group"], "points": pts2,
                         "origin_shift_m": s, "upstream_length_m": upstream_len, "changes": changes, "row": row})
    return elements


# ---------------------------------------------------------------- muscle law (Python copy for the derivation only;
# the Rust code uses solver/src/fe/elements/muscle.rs)
MAT = TABLES["muscle_material"]


def f_l(l, lopt, csh):
    return math.exp(-(((l / lopt) - 1) / csh) ** 2)


def sigma_pe(l, lopt, group):
    c, pm, smax = MAT["c_pe"][group], MAT["pe_max"][group], MAT["sigma_max_mpa"][group] * 1e6
    e = l / lopt - 1
    return 0.0 if e <= 0 else smax / (math.exp(c) - 1) * (math.exp(c / pm * e) - 1)


def moment_arm(points, theta, h=1e-5):
    return -(path_length(path_at(points, theta + h)) - path_length(path_at(points, theta - h))) / (2 * h)


def group_moment(elements, group, theta):
    m = 0.0
    for e in elements:
        if e["group"] != group:
            continue
        r = e["row"]
        fmax = MAT["sigma_max_mpa"][group] * 1e6 * r["pcsa_mm2"] * 1e-6
        l = path_length(path_at(e["points"], theta))
        m += fmax * f_l(l, r["l_opt_mm"] / 1000, r["c_sh"]) * moment_arm(e["points"], theta)
    return m


def report(elements):
    for e in elements:
        r90 = moment_arm(e["points"], math.radians(90))
        print(f"{e['name']:20s} L88 {path_length(e['points']) * 1000:6.1f} (T1 {e['row']['element_length_mm']}) "
              f"shift {e['origin_shift_m'] * 1000:+6.1f} mm  r90 {r90 * 1000:5.1f} mm")
    for g in ("flexor", "extensor"):
        ms = [(a, group_moment(elements, g, math.radians(a))) for a in range(40, 141, 5)]
        print(g, " ".join(f"{a}:{m:.1f}" for a, m in ms))


# ---------------------------------------------------------------- calibration of the flexion capacity
def calibrate_flexor_offset():
    """CALIBRATION: the one fitted number of the flexors. Table 1's PCSA and l_opt are kept, so with
    MoBL's flexor lever arms the flexion capacity peaks at 62 N m, 10% under the
    paper's 68.8 N m at 100°. The insertion (first lower-arm point) of every flexor is
    moved distally along the forearm by a common distance d, found by bisection so that
    M_f(100°) = 68.8 N m. The peak angle and the curve shape are not fitted."""
    target = TABLES["calibration_targets"]["max_isometric_flexion"]
    global FLEXOR_OFFSET_M
    lo, hi = 0.0, 0.015
    for _ in range(40):
        FLEXOR_OFFSET_M = 0.5 * (lo + hi)
        m = group_moment(build_elements(), "flexor", math.radians(target["angle_deg"]))
        if m < target["moment_nm"]:
            lo = FLEXOR_OFFSET_M
        else:
            hi = FLEXOR_OFFSET_M
    FLEXOR_OFFSET_M = round(0.5 * (lo + hi), 5)  # 0.01 mm: the precision that matters
    return FLEXOR_OFFSET_M


# ---------------------------------------------------------------- calibration of the extension capacity
def calibrate_triceps_base():
    """CALIBRATION: two fitted numbers for two targets, the peak angle and the moment
    of the extension capacity (paper: 38.6 N m at 90°). With the docs/model.md §6 extension
    based at MoBL's olecranon point, which sits on the posterior surface of the
    olecranon 21 mm distal of the axis at 90°, the lever is tilted and M_e peaks at
    60°. The base is moved towards the olecranon tip by a (towards the ulna's long
    axis, ⟂ the ulna), found by bisection so that dM_e/dθ = 0 at 90° (the peak), and
    by p (proximally along the ulna), found by bisection so that M_e(90°) = 38.6 N m.
    a sets the angle and p the magnitude, almost independently, so the two
    bisections alternate until neither changes by 0.01 µm. Table 1's PCSA and l_opt
    are kept; the origins are re-fitted to Table 1's 88° lengths in every evaluation
    (`build_elements`)."""
    global TRICEPS_BASE_ANTERIOR_M, TRICEPS_BASE_PROXIMAL_M
    target = TABLES["calibration_targets"]["max_isometric_extension"]
    t90 = math.radians(target["angle_deg"])
    dt = math.radians(0.5)

    def slope_and_moment():
        els = build_elements("extensor")
        m = lambda t: -group_moment(els, "extensor", t)  # noqa: E731
        return m(t90 + dt) - m(t90 - dt), m(t90) - target["moment_nm"]

    def bisect(name, lo, hi, which):
        # which = 0: the slope at 90° (grows with a); 1: M_e(90°) − target (grows with p)
        for _ in range(26):
            globals()[name] = 0.5 * (lo + hi)
            if slope_and_moment()[which] < 0:
                lo = globals()[name]
            else:
                hi = globals()[name]
        globals()[name] = 0.5 * (lo + hi)

    TRICEPS_BASE_ANTERIOR_M = TRICEPS_BASE_PROXIMAL_M = 0.0
    for _ in range(10):
        before = (TRICEPS_BASE_ANTERIOR_M, TRICEPS_BASE_PROXIMAL_M)
        bisect("TRICEPS_BASE_ANTERIOR_M", 0.0, 0.030, 0)
        bisect("TRICEPS_BASE_PROXIMAL_M", -0.010, 0.010, 1)
        if max(abs(x - y) for x, y in zip(before, (TRICEPS_BASE_ANTERIOR_M, TRICEPS_BASE_PROXIMAL_M))) < 1e-8:
            break
    else:
        raise RuntimeError("triceps base calibration did not converge")
    TRICEPS_BASE_ANTERIOR_M = round(TRICEPS_BASE_ANTERIOR_M, 5)  # 0.01 mm: the precision that matters
    TRICEPS_BASE_PROXIMAL_M = round(TRICEPS_BASE_PROXIMAL_M, 5)
    return TRICEPS_BASE_ANTERIOR_M, TRICEPS_BASE_PROXIMAL_M


# ---------------------------------------------------------------- mass properties (docs/model.md §6)
def lower_arm_mass():
    """docs/model.md §6: de Leva's (1996) forearm plus a hand of bones only (0.1 kg at 0.34 m),
    about 1.35 kg with the centre of mass ~0.14 m from the axis, and the paper's
    324 kg cm² about the elbow axis. Those three fix the central transverse inertia
    (61 kg cm², vs 64 kg cm² of de Leva's forearm alone); the axial inertia uses de
    Leva's forearm radius of gyration. The 0.4 kg hand mass sits on the forearm line at
    the distance that gives the paper's 760 kg cm²."""
    fa = SEGMENTS["deLeva1996"]["segments"]["forearm"]
    hand_bones_kg, hand_bones_r = 0.1, 0.34  # docs/model.md §6
    m = fa["mass_kg"] + hand_bones_kg
    d = (fa["mass_kg"] * fa["com_from_proximal_m"] + hand_bones_kg * hand_bones_r) / m
    inertia = TABLES["inertia"]
    i_axis = inertia["lower_arm_about_elbow_original_kg_cm2"] * 1e-4
    i_t = i_axis - m * d * d
    i_l = m * (fa["r_long"] * fa["L_m"]) ** 2
    f = distal_along_forearm()
    com = ELBOW_C + d * f
    tensor = i_t * (np.eye(3) - np.outer(f, f)) + i_l * np.outer(f, f)
    added = inertia["added_hand_mass_kg"]
    r_h = math.sqrt((inertia["lower_arm_about_elbow_with_added_mass_kg_cm2"] * 1e-4 - i_axis) / added)
    return {
        "mass_kg": r12(m),
        "com_m": r12(com),
        "inertia_about_com_kgm2": r12(tensor),
        "source": (f"de Leva (1996) forearm {fa['mass_kg']:.4f} kg, COM {fa['com_from_proximal_m']:.4f} m from the "
                   f"elbow (segment_params.json) + hand bones {hand_bones_kg} kg at {hand_bones_r} m (docs/model.md §6): "
                   f"{m:.4f} kg, COM {d:.4f} m from the axis on the forearm line; central transverse inertia "
                   f"{i_t * 1e4:.1f} kg cm² chosen so that the inertia about the elbow axis is the paper's "
                   f"{inertia['lower_arm_about_elbow_original_kg_cm2']} kg cm²; axial {i_l * 1e4:.1f} kg cm² "
                   f"from de Leva's forearm r_long = {fa['r_long']}·L. NB docs/model.md §6's own sum (255 + 0.1·0.34²) "
                   f"would be 371 kg cm²; the paper's 324 kg cm² is kept."),
        "hand_mass": {
            "mass_kg": added,
            "position_m": r12(ELBOW_C + r_h * f),
            "source": (f"paper: {added} kg added at the hand raises 324 to 760 kg cm², so it sits "
                       f"sqrt((760 − 324)·1e-4/{added}) = {r_h:.4f} m from the axis; placed on the forearm line"),
        },
    }


# ---------------------------------------------------------------- bones of the deformable lower arm
# The deformable lower arm models the ulna and the radius as chains of rigid slices
# (solver/src/arm/deformable/). Their centrelines and outer diameters come from the
# OpenSim arm26 bone meshes (upstream/geometry/*.vtp, CC BY 3.0), which arm26 attaches
# to its body r_ulna_radius_hand with an identity transform and unit scale, so the mesh
# coordinates are that body's frame: origin at the elbow joint centre, x anterior,
# y proximal, z lateral (right arm). MoBL has no bone meshes in this repository, hence
# arm26. The bones are carried over in forearm coordinates: each point is written as
# (n, f, a) in arm26's forearm frame (n its elbow axis, f towards its wrist, a = n × f),
# then placed at c + n·N + k·f·F + a·A in ours, with the coordinate along the forearm
# scaled by k = |our wrist − elbow| / |arm26's wrist − elbow| and the cross-section
# coordinates (and so the diameters) unscaled.
BONE_MESHES = {"ulna": "arm_r_ulna.vtp", "radius": "arm_r_radius.vtp"}
ARM26 = GEOM["models"]["arm26"]
# Stations along each bone, as fractions of its length from the proximal (0) to the
# distal (1) end: denser at the ends, where the epiphyses change shape quickly.
BONE_STATIONS = (0.0, 0.05, 0.1, 0.2, 0.3, 0.4, 0.5, 0.6, 0.7, 0.8, 0.9, 0.95, 1.0)
# Each station's values are the mean over the sections within ±2.5 % of the bone's
# length (about ±6 mm): the meshes are coarse (about 200 vertices per bone), so a
# single section jumps by several mm² between neighbouring cuts.
BONE_STATION_BAND = 0.025
BONE_SECTION_STEP_M = 0.0005
# The bone's long axis is the line fitted through the section centroids of its shaft,
# the middle 60 % of its length (the epiphyses are off-axis: olecranon, styloids).
BONE_SHAFT_RANGE = (0.2, 0.8)


def read_vtp(path):
    """Vertices (m) and triangles of an ASCII VTK PolyData file."""
    import xml.etree.ElementTree as ET
    root = ET.parse(path).getroot()
    points = root.find(".//Points/DataArray")
    polys = root.find(".//Polys")
    conn = polys.find("DataArray[@Name='connectivity']")
    offs = polys.find("DataArray[@Name='offsets']")
    for da in (points, conn, offs):
        assert da.get("format") == "ascii", f"{path}: only ASCII VTK data is read"
    pts = np.array(points.text.split(), float).reshape(-1, 3)
    conn = np.array(conn.text.split(), int)
    offs = np.array(offs.text.split(), int)
    cells = np.split(conn, offs[:-1])
    assert all(len(c) == 3 for c in cells), f"{path}: only triangles are read"
    return pts, np.array(cells)


def mesh_edges(tris):
    """The distinct edges of a triangle mesh (vertex index pairs)."""
    e = np.concatenate([tris[:, [0, 1]], tris[:, [1, 2]], tris[:, [2, 0]]])
    return np.unique(np.sort(e, axis=1), axis=0)


def plane_section(pts, edges, origin, normal):
    """Points where the mesh's edges cross the plane (x − origin)·normal = 0. The
    meshes are not closed and not consistently oriented, so the section is taken as a
    point cloud (its convex hull below), not as oriented loops."""
    d = (pts - origin) @ normal
    da, db = d[edges[:, 0]], d[edges[:, 1]]
    cut = (da > 0) != (db > 0)
    a, b = edges[cut, 0], edges[cut, 1]
    t = (da[cut] / (da[cut] - db[cut]))[:, None]
    return pts[a] + t * (pts[b] - pts[a])


def convex_hull_2d(p):
    """Counter-clockwise convex hull (Andrew's monotone chain)."""
    p = sorted(map(tuple, p))

    def turn(o, a, b):
        return (a[0] - o[0]) * (b[1] - o[1]) - (a[1] - o[1]) * (b[0] - o[0])

    lower, upper = [], []
    for q in p:
        while len(lower) >= 2 and turn(lower[-2], lower[-1], q) <= 0:
            lower.pop()
        lower.append(q)
    for q in reversed(p):
        while len(upper) >= 2 and turn(upper[-2], upper[-1], q) <= 0:
            upper.pop()
        upper.append(q)
    return np.array(lower[:-1] + upper[:-1])


def hull_area_centroid_widths(h):
    """Area, centroid and the smallest and largest caliper widths of a convex polygon."""
    x, y = h[:, 0], h[:, 1]
    x1, y1 = np.roll(x, -1), np.roll(y, -1)
    cross = x * y1 - x1 * y
    area = cross.sum() / 2
    centroid = np.array([((x + x1) * cross).sum(), ((y + y1) * cross).sum()]) / (6 * area)
    edges = np.roll(h, -1, axis=0) - h
    normals = np.c_[-edges[:, 1], edges[:, 0]] / np.linalg.norm(edges, axis=1)[:, None]
    w_min = min(np.ptp(h @ nrm) for nrm in normals)  # a convex polygon's width is attained on an edge normal
    w_max = max(np.linalg.norm(a - b) for a in h for b in h)
    return area, centroid, w_min, w_max


def bone_sections(pts, edges, u):
    """Sections ⟂ u every BONE_SECTION_STEP_M along the bone: (s along u, area,
    centroid (3-D), smallest width, largest width), with s from the bone's proximal end."""
    e1 = np.cross(u, [1.0, 0.0, 0.0])
    e1 /= np.linalg.norm(e1)
    e2 = np.cross(u, e1)
    s_all = pts @ u
    s0, s1 = s_all.min(), s_all.max()
    out = []
    for s in np.arange(s0 + BONE_SECTION_STEP_M / 2, s1, BONE_SECTION_STEP_M):
        q = plane_section(pts, edges, s * u, u)
        if len(q) < 3:
            continue
        h = convex_hull_2d(np.c_[q @ e1, q @ e2])
        if len(h) < 3:
            continue
        area, c2, w_min, w_max = hull_area_centroid_widths(h)
        out.append((s - s0, area, s * u + c2[0] * e1 + c2[1] * e2, w_min, w_max))
    return out, s1 - s0, s0


def bone_axis(pts, edges):
    """Unit long axis of a bone, proximal → distal (arm26's y is proximal)."""
    u = np.array([0.0, -1.0, 0.0])
    for _ in range(4):
        secs, length, _ = bone_sections(pts, edges, u)
        lo, hi = BONE_SHAFT_RANGE
        shaft = np.array([c for s, _, c, _, _ in secs if lo * length <= s <= hi * length])
        _, _, vt = np.linalg.svd(shaft - shaft.mean(axis=0))
        u = vt[0] * np.sign(vt[0] @ u)
    return u


def bone_stations(name):
    """The bone's stations in arm26's body frame: fraction, centre, area-equivalent
    outer diameter, smallest and largest width. A station's centre is the mean
    centroid of its band placed at the station's own position along the axis, so the
    end stations (fractions 0 and 1) lie on the centreline at the bone's extreme
    points."""
    pts, tris = read_vtp(UPSTREAM / "geometry" / BONE_MESHES[name])
    edges = mesh_edges(tris)
    u = bone_axis(pts, edges)
    secs, length, s0 = bone_sections(pts, edges, u)
    rows = []
    for frac in BONE_STATIONS:
        lo, hi = (frac - BONE_STATION_BAND) * length, (frac + BONE_STATION_BAND) * length
        band = [x for x in secs if lo <= x[0] <= hi]
        area = np.mean([x[1] for x in band])
        # centroid offsets ⟂ the axis, averaged, then put at the station's s
        offset = np.mean([x[2] - u * (u @ x[2]) for x in band], axis=0)
        centre = offset + u * (s0 + frac * length)
        rows.append({"fraction": frac, "centre": centre, "outer_diameter_m": 2 * math.sqrt(area / math.pi),
                     "width_min_m": float(np.mean([x[3] for x in band])),
                     "width_max_m": float(np.mean([x[4] for x in band]))})
    return rows, length


def transfer_frame(n, elbow, wrist):
    """The frame the bones are carried in: t along the forearm line elbow → wrist (the
    line itself, not made ⟂ the elbow axis), a = n × t (the anterior side, ⟂ both),
    m = t × a (the elbow axis tilted by the carrying angle into the plane ⟂ t), and the
    elbow-to-wrist distance. Carrying the bones in the frames of the two forearm lines
    maps arm26's wrist onto ours: arm26's carrying angle (the wrist 13° lateral of the
    plane ⟂ its elbow axis) is larger than MoBL's in our posture (8°), so the same
    coordinates in frames whose f is made ⟂ n would put arm26's distal radius 21 mm
    lateral of our wrist, outside the forearm."""
    t = wrist - elbow
    length = float(np.linalg.norm(t))
    t = t / length
    a = np.cross(n, t)
    a /= np.linalg.norm(a)
    return t, a, np.cross(t, a), length


def arm26_forearm(stations):
    """arm26's elbow joint centre (the r_elbow child frame's origin in r_ulna_radius_hand),
    elbow axis (its r_elbow rotation axis, given in the humerus frame, which at flexion 0
    is parallel to the forearm body's) and wrist: arm26 has no wrist joint, so the
    midpoint of the distal ends of the radius and the ulna."""
    n = np.asarray(ARM26["joints"]["r_elbow"]["spatial_transform"][0]["axis"], float)
    n /= np.linalg.norm(n)
    elbow = np.asarray(ARM26["joints"]["r_elbow"]["frames"]["r_ulna_radius_hand_offset"]["translation_m"], float)
    wrist = 0.5 * (stations["ulna"][-1]["centre"] + stations["radius"][-1]["centre"])
    return n, elbow, wrist


def bones_json():
    stations, lengths = {}, {}
    for name in BONE_MESHES:
        stations[name], lengths[name] = bone_stations(name)
    n26, elbow26, wrist26 = arm26_forearm(stations)
    t26, a26, m26, l26 = transfer_frame(n26, elbow26, wrist26)
    t, a, m, ours = transfer_frame(AXIS, ELBOW_C, WRIST)
    k = ours / l26
    carrying = {name: math.degrees(math.asin(nn @ (w - e) / np.linalg.norm(w - e)))
                for name, nn, e, w in (("arm26", n26, elbow26, wrist26), ("ours", AXIS, ELBOW_C, WRIST))}

    def place(p):
        d = p - elbow26
        return ELBOW_C + (d @ m26) * m + k * (d @ t26) * t + (d @ a26) * a

    out = {
        "note": ("centrelines and outer diameters of the ulna and the radius for the deformable lower arm, in the "
                 "global frame at θ0 (lower-arm points). Stations are fractions of each bone's length from its "
                 "proximal (0) to its distal (1) end; centre_m is the centreline point there, outer_diameter_m "
                 "the diameter of the circle with the area of the bone's convex cross-section ⟂ its long axis, "
                 "width_min_m / width_max_m that section's smallest and largest caliper widths (for reference). "
                 "Each value is the mean over ±2.5 % of the bone's length. The only arm26 numbers in this file "
                 "(source.upstream's arm26 entry, written before this section, says cross-check only)."),
        "source": (f"OpenSim arm26 bone meshes {', '.join(BONE_MESHES.values())} "
                   f"({ARM26['source']['repo']}, Geometry/, commit {ARM26['source']['repo_head']}; CC BY 3.0, the "
                   "OpenSim Development Team after K. Holzbaur), copied to solver/data/upstream/geometry/, in arm26's "
                   "body r_ulna_radius_hand (origin at the elbow joint centre)"),
        "derivation": (f"scripts/arm_derive_geometry.py: sections ⟂ each bone's long axis (fitted through the "
                       f"shaft's section centroids) every {BONE_SECTION_STEP_M * 1000:.1f} mm, convex hull of the "
                       "section's points (the meshes are open and not consistently oriented); carried from arm26's "
                       "forearm frame into ours with the same coordinates, the one along the forearm scaled by "
                       f"|wrist − elbow| = {ours:.4f} m over arm26's {l26:.4f} m (k = {k:.4f}), diameters unscaled. "
                       "Each frame: t along the forearm line elbow → wrist (arm26's wrist: the midpoint of the "
                       "distal ends of radius and ulna), a = n × t with n the model's elbow axis, m = t × a. The "
                       "line is used as it is, not made ⟂ n, so that arm26's wrist lands on ours: the carrying "
                       f"angles differ (arm26 {carrying['arm26']:.1f}°, ours {carrying['ours']:.1f}°)"),
        "forearm_scale": r12(k),
    }
    for name in BONE_MESHES:
        rows = stations[name]
        out[name] = {
            "length_m": r12(np.linalg.norm(place(rows[-1]["centre"]) - place(rows[0]["centre"]))),
            "arm26_length_m": r12(lengths[name]),
            "stations": [{"fraction": r["fraction"], "centre_m": r12(place(r["centre"])),
                          "outer_diameter_m": r12(r["outer_diameter_m"]), "width_min_m": r12(r["width_min_m"]),
                          "width_max_m": r12(r["width_max_m"])} for r in rows],
        }
    return out


def r12(v):
    """Rounded to 1e-12 (m, kg m², ...): far below any physical meaning, and it keeps the
    written file identical across platforms' last-bit differences, for --check."""
    if isinstance(v, (list, tuple, np.ndarray)):
        return [r12(x) for x in v]
    return round(float(v), 12)


def point_json(p):
    return {"label": p["label"], "bone": p["bone"], "body": "lower_arm" if is_lower(p["bone"]) else "upper_arm",
            "position_m": [round(float(x), 9) for x in p["position"]]}


def material_json(group):
    return {"sigma_max": MAT["sigma_max_mpa"][group] * 1e6, "c_short": MAT["c_short"][group],
            "c_leng": MAT["c_leng"][group], "c_mvl": MAT["c_mvl"][group], "pe_max": MAT["pe_max"][group],
            "c_pe": MAT["c_pe"][group], "damping": MAT["damping_ns_per_m2"][group],
            "v_max_lopt_per_s": MAT["v_max_lopt_per_s"][group]}


def arm_json():
    d = calibrate_flexor_offset()
    ta, tp = calibrate_triceps_base()
    els = build_elements()
    h = SHOULDER - ELBOW_C
    a26 = GEOM["models"]["arm26"]
    return els, {
        "format": "armsim-arm/1",
        "description": ("Right arm of Östh, Brolin & Happee (2012) for the armsim FE arm: fixed upper arm (humerus + "
                        "shoulder girdle points), rigid lower arm (ulna, radius, hand) rotating about the elbow "
                        "flexion axis, 12 Hill line muscles of Table 1. Generated by scripts/arm_derive_geometry.py "
                        "- do not edit by hand; see docs/arm-model.md."),
        "units": "SI (m, kg, kg m², m², Pa, N s/m²); fields ending in _deg are degrees",
        "frame": ("docs/model.md §2 global frame: x anterior, y left (medial for this right arm), z up; origin at MoBL's "
                  "thorax origin. OpenSim (x anterior, y up, z right) maps as (x, y, z) -> (x, -z, y)."),
        "source": {
            "paper": TABLES["source"],
            "upstream": [
                {"model": "MoBL-ARMS 4.1 (Saul et al. 2015, built on Holzbaur et al. 2005)",
                 "repo": MOBL["source"]["repo"], "path": MOBL["source"]["path"], "commit": MOBL["source"]["commit"],
                 "credits": MOBL["credits"],
                 "licence": ("not stated in the model file; the official distribution is the "
                             "simtk.org project 'MoBL-ARMS Upper Extremity Model' - see upstream for its terms"),
                 "used_for": "bodies, elbow joint, all 9 muscle paths (the 12 elements)"},
                {"model": "OpenSim arm26", "repo": a26["source"]["repo"], "path": a26["source"]["path"],
                 "commit": a26["source"]["repo_head"],
                 "credits": a26["credits"].split(" License:")[0],
                 "licence": "CC BY 3.0 (stated in the model's credits: http://creativecommons.org/licenses/by/3.0/)",
                 "used_for": "cross-check only (moment arms in docs/arm-model.md); no arm26 number is in this file"},
                {"model": "segment inertia", "source": SEGMENTS["deLeva1996"]["reference"]},
            ],
            "upstream_data": "solver/data/upstream/{arm_geometry.json, paper_tables.json, segment_params.json}",
            "derivation": "scripts/arm_derive_geometry.py",
            "changes": [
                "frame: MoBL thorax frame rotated to docs/model.md §2 (groundthorax joint ignored)",
                (f"posture: plane of elevation {POSTURE['elv_angle_deg']}° (MoBL default 90°), elevation "
                 f"{POSTURE['shoulder_elv_deg']}°, rotation {POSTURE['shoulder_rot_deg']}°, scapula/clavicle at MoBL "
                 f"defaults, forearm pro_sup 0 (neutral), wrist 0; elbow at θ0 = {THETA0_DEG}°, i.e. MoBL "
                 f"elbow_flexion {math.degrees(Q_REF):.3f}° (θ = q + {math.degrees(THETA_OFFSET):.3f}°)"),
                "wrap objects not used: straight line segments through the via points (docs/model.md §3)",
                "MovingPathPoints evaluated at pro_sup = 0 (natural cubic spline for SimmSpline)",
                "ulna, radius and hand merged into one rigid lower arm (wrist at 0)",
                ("the 12 Table 1 elements: per-element origin/insertion moves listed in muscles[].changes; "
                 "Table 1 PCSA, l_opt and C_sh kept"),
                (f"flexion capacity calibration: every flexor's first lower-arm point moved {d * 1000:.2f} mm "
                 "distally along the forearm (one fitted number)"),
                (f"extension capacity calibration: the base of every triceps' rigid extension is MoBL's olecranon "
                 f"point moved towards the olecranon tip, {ta * 1000:.2f} mm towards the ulna's long axis (sets the "
                 f"peak at 90°) and {tp * 1000:.2f} mm proximally along the ulna (sets 38.6 N m at 90°): two "
                 "fitted numbers"),
                ("triceps: 20 mm rigid extension behind that point (docs/model.md §6); humeral via point P4 dropped (no "
                 "contact from 50° to 140°)"),
                "mass properties: docs/model.md §6 values, see lower_arm.source (MoBL's body masses are not used)",
            ],
        },
        "posture": {
            "plane_of_elevation_deg": POSTURE["elv_angle_deg"], "shoulder_elevation_deg": POSTURE["shoulder_elv_deg"],
            "shoulder_rotation_deg": POSTURE["shoulder_rot_deg"], "pronation_supination_deg": POSTURE["pro_sup_deg"],
            "humerus_flexion_deg": round(math.degrees(math.atan2(-h[0], h[2])), 3),
            "humerus_abduction_deg": round(math.degrees(math.atan2(h[1], h[2])), 3),
            "opensim_elbow_flexion_at_reference_deg": round(math.degrees(Q_REF), 6),
        },
        "reference_flexion_deg": THETA0_DEG,
        "landmarks": {"shoulder_centre_m": r12(SHOULDER), "wrist_centre_m": r12(WRIST),
                      "note": ("shoulder = MoBL humerus origin (glenohumeral centre); wrist = MoBL radiocarpal "
                               "joint centre, on the lower arm, at θ0; the elbow centre is elbow_axis.point_m")},
        "elbow_axis": {"point_m": r12(ELBOW_C), "direction": r12(AXIS),
                       "note": ("MoBL elbow joint centre and axis; a right-handed rotation about `direction` flexes. A lower-arm point "
                                "p0 given at θ0 is at p(θ) = c + R(direction, θ − θ0)(p0 − c).")},
        "lower_arm": lower_arm_mass(),
        "bones": bones_json(),
        "muscle_material": {"flexor": material_json("flexor"), "extensor": material_json("extensor")},
        "muscles": [{
            "name": e["name"], "group": e["group"], "upstream_muscle": e["upstream"],
            "pcsa_m2": r12(e["row"]["pcsa_mm2"] * 1e-6), "l_opt_m": r12(e["row"]["l_opt_mm"] * 1e-3), "c_sh": e["row"]["c_sh"],
            "table1_length_m": r12(e["row"]["element_length_mm"] * 1e-3),
            "origin": point_json(e["points"][0]),
            "via_points": [point_json(p) for p in e["points"][1:-1]],
            "insertion": point_json(e["points"][-1]),
            "changes": e["changes"],
        } for e in els],
    }


if __name__ == "__main__":
    els, doc = arm_json()
    report(els)
    text = json.dumps(doc, indent=1, ensure_ascii=False) + "\n"
    if "--check" in sys.argv:
        if OUT.read_text() != text:
            print(f"{OUT} is out of date: re-run scripts/arm_derive_geometry.py")
            sys.exit(1)
        print(f"{OUT} is up to date")
    else:
        OUT.write_text(text)
        print(f"wrote {OUT}  (flexor offset {FLEXOR_OFFSET_M * 1000:.2f} mm, triceps base "
              f"{TRICEPS_BASE_ANTERIOR_M * 1000:.2f} mm towards the ulna's axis, "
              f"{TRICEPS_BASE_PROXIMAL_M * 1000:.2f} mm proximally)")
