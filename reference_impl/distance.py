"""Exact signed distance (placeholder until the kernels land)."""


def signed_distance(A, B):
    raise NotImplementedError("kernels not written yet")
