"""Motion capture to joint angles: loading and posing a BVH clip, and retargeting it (longest clip)."""

import pytest

CLIP = "cmu_94_01_indian_dance"


@pytest.fixture(scope="module")
def clip_file():
    from scabench.motion.data import clip_path

    try:
        path = clip_path(CLIP, download=False)
    except (FileNotFoundError, ValueError) as exc:
        pytest.skip(f"{CLIP} is not on the data path: {exc}")
    if not path.exists():
        pytest.skip(f"{CLIP} is not on the data path")
    return path


def test_bvh_load_and_pose(benchmark, clip_file):
    from scabench.motion.mocap.bvh import global_transforms, load_bvh

    def load_and_pose():
        return global_transforms(load_bvh(clip_file))[0]

    benchmark.group = "motion capture: BVH load + forward kinematics, 3602 frames"
    positions = benchmark.pedantic(load_and_pose, rounds=3, iterations=1, warmup_rounds=1)
    assert positions.shape[0] == 3602


def test_retarget_full_clip(benchmark, clip_file):
    from scabench.motion.humanoid import load_humanoid, retarget_clip

    model = load_humanoid()
    benchmark.group = "retargeting: full clip onto the humanoid"
    result = benchmark.pedantic(retarget_clip, args=(CLIP, model), rounds=2, iterations=1, warmup_rounds=1)
    assert result.q.shape[1] == model.n_dof
