#!/usr/bin/env python3
"""Golden fixtures for vguide-shared, from libraries nobody in vguide wrote.

- positions: scipy.interpolate.Akima1DInterpolator (default method "akima", not "makima"),
  one interpolator per coordinate over t_i = i;
- g: s -> t: scipy.interpolate.PchipInterpolator;
- orientations: a literal SQUAD written from docs/architecture.md §3 on numpy-quaternion's quaternion
  type (its multiply, log, exp), with numpy-quaternion's own slerp as a cross-check;
- chord XSpline: the composition of the three above.

Run from the repository root:  python3 shared/tests/golden/gen.py
Writes shared/tests/golden/golden.json (committed; the Rust tests need no Python).
Requires: pip install scipy numpy numpy-quaternion
"""

import json
import os

import numpy as np
import quaternion as nq  # numpy-quaternion
import scipy
from scipy.interpolate import Akima1DInterpolator, PchipInterpolator

RNG = np.random.default_rng(20201001)
OUT = os.path.join(os.path.dirname(os.path.abspath(__file__)), "golden.json")


def eval_params(n, per_segment=7):
    """Evaluation parameters: knots, interior points, and both ends."""
    ts = []
    for i in range(n - 1):
        for k in range(per_segment):
            ts.append(i + k / per_segment)
    ts.append(n - 1.0)
    ts += list(RNG.uniform(0, n - 1, 5))
    return np.array(ts)


# ---------------------------------------------------------------- Akima (positions)
def akima_case(name, points):
    points = np.asarray(points, dtype=float)
    n = len(points)
    t = np.arange(n, dtype=float)
    at = eval_params(n)
    if n == 2:
        # Akima1DInterpolator has no defined end rule for two points: docs/architecture.md §3 says a line.
        value = points[0] + np.outer(at, points[1] - points[0])
        deriv = np.tile(points[1] - points[0], (len(at), 1))
        oracle = "straight line (docs/architecture.md §3: two key points)"
    else:
        value = np.zeros((len(at), 3))
        deriv = np.zeros((len(at), 3))
        for c in range(3):
            ip = Akima1DInterpolator(t, points[:, c])  # default method="akima"
            value[:, c] = ip(at)
            deriv[:, c] = ip(at, 1)
        oracle = "scipy.interpolate.Akima1DInterpolator(method='akima')"
    return {
        "name": name,
        "oracle": oracle,
        "points": points.tolist(),
        "t": at.tolist(),
        "value": value.tolist(),
        "derivative": deriv.tolist(),
    }


def binary_grid(values):
    """Coordinates that are exact binary fractions, so 0/0 in Akima's weights is exact."""
    return [[float(x) for x in v] for v in values]


akima_cases = [
    akima_case(
        "uneven_spacing",
        [[0, 0, 0], [0.01, 0.002, 0], [0.25, 0.1, 0.05], [0.27, 0.3, 0.05], [0.9, 0.35, 0.2], [1.0, 0.0, 0.1]],
    ),
    akima_case("collinear", [[0.1 * i, 0.05 * i - 0.2, 0.3] for i in range(7)]),
    # An exact 0/0 flat run: y constant over 4 knots then steps; binary fractions only.
    akima_case(
        "flat_run_zero_over_zero",
        binary_grid(
            [[0, 0.5, 0.25], [0.25, 0.5, 0.25], [0.5, 0.5, 0.25], [0.75, 0.5, 0.25], [1.0, 0.75, 0.5], [1.25, 1.0, 0.5], [1.5, 1.0, 0.5]]
        ),
    ),
    akima_case("fixed_point", [[0.4, -0.1, 0.3]] * 5),
    akima_case("two_points", [[0.1, 0.2, 0.3], [0.5, -0.1, 0.35]]),
    akima_case("three_points", [[0.0, 0.0, 0.0], [0.1, 0.3, 0.0], [0.4, 0.2, 0.1]]),
    akima_case("random_walk_60", np.cumsum(RNG.normal(0, 0.02, (60, 3)), axis=0) + [0.4, 0, 0.3]),
]


# ---------------------------------------------------------------- PCHIP (g: s -> t)
def pchip_case(name, x, y):
    x = np.asarray(x, dtype=float)
    y = np.asarray(y, dtype=float)
    ip = PchipInterpolator(x, y)
    at = np.concatenate([x, np.linspace(x[0], x[-1], 41), RNG.uniform(x[0], x[-1], 5)])
    return {
        "name": name,
        "x": x.tolist(),
        "y": y.tolist(),
        "at": at.tolist(),
        "value": ip(at).tolist(),
        "derivative": ip(at, 1).tolist(),
    }


pchip_cases = [
    pchip_case("uneven_increasing", [0, 0.01, 0.3, 0.31, 0.9, 1.4], range(6)),
    pchip_case("two_points", [0, 0.7], [0, 1]),
    pchip_case("three_points", [0, 0.2, 1.0], [0, 1, 2]),
    pchip_case("random_60", np.cumsum(RNG.uniform(0.001, 0.05, 60)) - 0.001, range(60)),
    pchip_case("non_monotone_y", [0, 1, 2, 3, 4, 5], [0, 1, 0.5, 0.5, 2, 1]),
]


# ---------------------------------------------------------------- SQUAD (orientations)
def qarr(keys):
    return [nq.quaternion(*k).normalized() for k in keys]


def qlog(q):
    # numpy-quaternion's log (scalar part log|q| = 0 for unit quaternions)
    return np.log(q)


def qexp(v):
    return np.exp(v)


def slerp(u, p, q):
    """docs/architecture.md §3: Slerp(u; p, q) = p·exp(u·log(p⁻¹q)), no sign flip inside."""
    return p * qexp(u * qlog(p.inverse() * q))


def squad_eval(keys_in, ts):
    keys = list(keys_in)
    # docs/architecture.md §3: flip signs so consecutive keys have a non-negative dot product.
    for i in range(1, len(keys)):
        a, b = nq.as_float_array(keys[i - 1]), nq.as_float_array(keys[i])
        if np.dot(a, b) < 0:
            keys[i] = -keys[i]
    n = len(keys)
    # Eq. (22), a_0 = q_0, a_{N-1} = q_{N-1}.
    inter = list(keys)
    for i in range(1, n - 1):
        qi_inv = keys[i].inverse()
        inter[i] = keys[i] * qexp(-(qlog(qi_inv * keys[i + 1]) + qlog(qi_inv * keys[i - 1])) / 4)
    out = []
    for t in ts:
        i = min(int(np.floor(t)), n - 2)
        u = t - i
        # Eq. (12)
        q = slerp(2 * u * (1 - u), slerp(u, keys[i], keys[i + 1]), slerp(u, inter[i], inter[i + 1]))
        out.append(q)
    return keys, inter, out


def squad_case(name, keys):
    qs = qarr(keys)
    n = len(qs)
    at = eval_params(n)
    fixed, inter, vals = squad_eval(qs, at)
    # Cross-check the literal slerp against numpy-quaternion's slerp_evaluate on the keys.
    for i in range(n - 1):
        for u in (0.25, 0.5, 0.75):
            ours = nq.as_float_array(slerp(u, fixed[i], fixed[i + 1]))
            theirs = nq.as_float_array(nq.slerp_evaluate(fixed[i], fixed[i + 1], u))
            assert np.allclose(ours, theirs, atol=1e-13) or np.allclose(ours, -theirs, atol=1e-13), (name, i, u)
    return {
        "name": name,
        "keys": [list(map(float, k)) for k in keys],
        "t": at.tolist(),
        "value": [nq.as_float_array(q).tolist() for q in vals],
        "intermediates": [nq.as_float_array(q).tolist() for q in inter],
    }


def axis_angle(axis, angle):
    axis = np.asarray(axis, float) / np.linalg.norm(axis)
    return [np.cos(angle / 2), *(np.sin(angle / 2) * axis)]


def random_rotations(n, step):
    q = nq.quaternion(1, 0, 0, 0)
    out = []
    for _ in range(n):
        out.append(nq.as_float_array(q).tolist())
        v = RNG.normal(0, 1, 3)
        v *= step / np.linalg.norm(v)
        q = q * np.exp(nq.quaternion(0, *(v / 2)))
    return out


sign_flipped = [axis_angle([0, 0, 1], a) for a in (0.0, 0.5, 1.1, 1.9, 2.4)]
sign_flipped[1] = [-x for x in sign_flipped[1]]
sign_flipped[3] = [-x for x in sign_flipped[3]]

squad_cases = [
    squad_case("about_z", [axis_angle([0, 0, 1], a) for a in (0.0, 0.3, 0.9, 1.0, 2.0)]),
    squad_case("sign_flipped", sign_flipped),
    squad_case("two_keys", [axis_angle([1, 0, 0], 0.0), axis_angle([1, 1, 0], 1.2)]),
    squad_case("general", [axis_angle([1, 2, 3], 0.1), axis_angle([0, 1, 0], 0.8), axis_angle([1, -1, 0.5], 1.4),
                           axis_angle([0.2, 0.1, 1], 2.2), axis_angle([1, 0, 0], 2.9)]),
    squad_case("random_55", random_rotations(55, 0.25)),
]


# ---------------------------------------------------------------- chord XSpline
def coupled_distance(pa, qa, pb, qb, lever):
    d = qa.inverse() * qb
    v = np.array([d.x, d.y, d.z])
    dth = 2 * np.arctan2(np.linalg.norm(v), abs(d.w))
    return np.sqrt(np.sum((np.asarray(pb) - np.asarray(pa)) ** 2) + (lever * dth) ** 2)


def xspline_case(name, positions, orientations, lever=0.1):
    positions = np.asarray(positions, float)
    qs = qarr(orientations)
    n = len(qs)
    s = [0.0]
    for i in range(n - 1):
        s.append(s[-1] + coupled_distance(positions[i], qs[i], positions[i + 1], qs[i + 1], lever))
    s = np.array(s)
    g = PchipInterpolator(s, np.arange(n, dtype=float))
    at = np.concatenate([s, np.linspace(0, s[-1], 37)])
    t = np.clip(g(at), 0, n - 1)
    if n == 2:
        pos = positions[0] + np.outer(t, positions[1] - positions[0])
    else:
        pos = np.stack([Akima1DInterpolator(np.arange(n, dtype=float), positions[:, c])(t) for c in range(3)], axis=1)
    _, _, rot = squad_eval(qs, t)
    return {
        "name": name,
        "lever_arm_m": lever,
        "key_points": [
            {"position": positions[i].tolist(), "orientation": list(map(float, orientations[i]))} for i in range(n)
        ],
        "knot_s": s.tolist(),
        "s": at.tolist(),
        "t": t.tolist(),
        "position": pos.tolist(),
        "orientation": [nq.as_float_array(q).tolist() for q in rot],
    }


xspline_cases = [
    xspline_case(
        "pure_rotation_fixed_point",
        [[0.5, 0.0, 0.3]] * 5,
        [axis_angle([0, 1, 0], a) for a in (0.0, 0.4, 0.7, 1.3, 1.6)],
    ),
    xspline_case(
        "contour_like",
        [[0.3 + 0.1 * np.cos(a), 0.1 * np.sin(a), 0.2] for a in np.linspace(0, 3, 9)],
        [axis_angle([np.cos(a), np.sin(a), 0.3], 2.5 + 0.1 * a) for a in np.linspace(0, 3, 9)],
    ),
    xspline_case(
        "two_key_points",
        [[0.0, 0.0, 0.0], [0.2, 0.1, 0.0]],
        [axis_angle([0, 0, 1], 0.0), axis_angle([0, 0, 1], 0.5)],
        lever=0.25,
    ),
    xspline_case(
        "random_52",
        np.cumsum(RNG.normal(0, 0.01, (52, 3)), axis=0) + [0.4, 0, 0.3],
        random_rotations(52, 0.1),
    ),
]

doc = {
    "generator": "shared/tests/golden/gen.py",
    "scipy_version": scipy.__version__,
    "numpy_version": np.__version__,
    "numpy_quaternion_version": getattr(nq, "__version__", "unknown"),
    "akima": akima_cases,
    "pchip": pchip_cases,
    "squad": squad_cases,
    "xspline_chord": xspline_cases,
}
with open(OUT, "w") as f:
    json.dump(doc, f, indent=1)
print(f"wrote {OUT}: {len(akima_cases)} akima, {len(pchip_cases)} pchip, {len(squad_cases)} squad, "
      f"{len(xspline_cases)} xspline cases")
