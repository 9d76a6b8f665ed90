"""The paper-faithful variant (placeholder until written)."""


def signed_distance(A, B):
    raise NotImplementedError("paper variant not written yet")
