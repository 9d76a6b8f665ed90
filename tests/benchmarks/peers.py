"""coal peers of the benchmarks: geometry per shape and the per-call timing loop.

The peer of every kernel is coal's ``coal.distance`` called once per pair from Python in the same
run ("per call": geometry and transforms built beforehand, a fresh ``DistanceResult`` per call, so
the figure includes the ~1 us of Python/pybind overhead a user of coal pays per query). coal has no
elliptical capsule, so those shapes enter as ``coal.Convex`` of a lat-long tessellation on the exact
surface at the resolution of ``scabench.backends.tessellation``'s "fine" level (48 around, 12
rings per cap), built here directly (that module also measures each mesh's Hausdorff error, which
costs ~50 ms a shape and is not what is being timed).
"""

import time

import numpy as np

import reference_impl as ri

#: Pairs timed for the coal peer (per-call Python loop) of primitive pairs / of pairs with a hull.
COAL_SAMPLE = 2_000
#: Pairs with a hull (slow to build: scipy ConvexHull per shape; fewer make the figure noisier).
COAL_HULL_SAMPLE = 200
#: Tessellation of the hulls ("fine": vertices per ring, rings per half-ellipsoid cap).
HULL_AROUND = 48
HULL_RINGS = 12


def _frame(rotation, center):
    import coal

    return coal.Transform3s(np.array(rotation, dtype=np.float64), np.array(center, dtype=np.float64))


def _hull(semi_axes, half_length):
    """``coal.Convex`` of the lat-long tessellation of an elliptical capsule (local frame)."""
    import coal
    from scipy.spatial import ConvexHull

    a, b, c = (float(x) for x in semi_axes)
    h = float(half_length)
    theta = 2.0 * np.pi * np.arange(HULL_AROUND) / HULL_AROUND
    phis = 0.5 * np.pi * np.arange(HULL_RINGS) / HULL_RINGS
    rings = [np.array([[0.0, 0.0, -c - h], [0.0, 0.0, c + h]])]
    for phi in phis:
        for sign in (-1.0, 1.0):
            rings.append(np.column_stack([a * np.cos(phi) * np.cos(theta), b * np.cos(phi) * np.sin(theta),
                                          np.full_like(theta, sign * (c * np.sin(phi) + h))]))
    vertices = np.unique(np.concatenate(rings), axis=0)
    faces = ConvexHull(vertices).simplices
    points = coal.StdVec_Vec3s()
    points.extend(list(vertices))
    triangles = coal.StdVec_Triangle()
    triangles.extend([coal.Triangle(int(i), int(j), int(k)) for i, j, k in faces])
    return coal.Convex(points, triangles)


def coal_geometry(shape):
    """coal geometry and transform of one single shape (elliptical capsules: a fine hull)."""
    import coal

    if isinstance(shape, ri.Sphere):
        return coal.Sphere(float(shape.radius)), _frame(np.eye(3), shape.center)
    if isinstance(shape, ri.Capsule):
        a, b = np.asarray(shape.a), np.asarray(shape.b)
        axis = b - a
        length = float(np.linalg.norm(axis))
        if length == 0.0:
            return coal.Sphere(float(shape.radius)), _frame(np.eye(3), a)
        z = axis / length
        x = np.cross(z, [1.0, 0, 0] if abs(z[0]) < 0.9 else [0, 1.0, 0])
        x /= np.linalg.norm(x)
        return coal.Capsule(float(shape.radius), length), _frame(np.column_stack([x, np.cross(z, x), z]), 0.5 * (a + b))
    if isinstance(shape, ri.Ellipsoid):
        return coal.Ellipsoid(*map(float, shape.semi_axes)), _frame(shape.rotation, shape.center)
    return _hull(shape.semi_axes, shape.half_length), _frame(shape.rotation, shape.center)


def coal_pairs(A, B, n):
    """coal geometry of the first ``n`` pairs of two batches."""
    return [(*coal_geometry(A[i]), *coal_geometry(B[i])) for i in range(min(n, len(A)))]


def coal_ns_per_call(prepared, repeats=7, min_seconds=0.5, max_loops=400):
    """Best loop's nanoseconds per ``coal.distance`` call over the prepared pairs.

    At least ``repeats`` loops, and more until ``min_seconds`` have passed (up to ``max_loops``):
    on a shared machine the best loop of a longer window is the stable figure.
    """
    import coal

    request = coal.DistanceRequest()
    best = np.inf
    start = time.perf_counter()
    for loop in range(max_loops):
        t0 = time.perf_counter()
        for ga, ta, gb, tb in prepared:
            coal.distance(ga, ta, gb, tb, request, coal.DistanceResult())
        best = min(best, time.perf_counter() - t0)
        if loop + 1 >= repeats and time.perf_counter() - start >= min_seconds:
            break
    return best / max(len(prepared), 1) * 1e9


def uses_hull(kind_a, kind_b):
    return "elliptical_capsule" in (kind_a, kind_b)
