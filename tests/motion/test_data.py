"""Finding and verifying the clips: SCABENCH_DATA, the shared folder, the download cache, checksums.

No test touches the network: downloads go through file:// URLs or a fake pooch downloader.
"""

import hashlib
import re
from pathlib import Path
from urllib.parse import unquote

import pytest

import scabench.motion.data as data
from scabench.motion.data import (
    CMU_CREDIT,
    ChecksumError,
    ClipEntry,
    ClipNotFoundError,
    clip_path,
    load_clip,
    load_clip_registry,
    resolve_clip,
)

CHAIN = Path(__file__).resolve().parents[1] / "data" / "bvh" / "chain.bvh"


def entry_for(content: bytes, url: str = "https://example.invalid/chain.bvh", frames: int = 5) -> ClipEntry:
    return ClipEntry(
        name="test_chain",
        file="mocap/test_chain.bvh",
        sha256=hashlib.sha256(content).hexdigest(),
        url=url,
        trial="",
        frames=frames,
        fps=120.0,
        skeleton_map="",
        description="synthetic",
    )


@pytest.fixture
def content():
    return CHAIN.read_bytes()


@pytest.fixture
def isolated(tmp_path, monkeypatch):
    """No SCABENCH_DATA, and a repository root whose ../shared/data is an empty temporary folder."""
    monkeypatch.delenv(data.DATA_ENV_VAR, raising=False)
    repo = tmp_path / "checkout" / "main"
    repo.mkdir(parents=True)
    monkeypatch.setattr(data, "REPO_ROOT", repo)
    return tmp_path / "checkout" / "shared" / "data"


def test_scabench_data_is_used_when_set(tmp_path, monkeypatch, content):
    folder = tmp_path / "mydata"
    (folder / "mocap").mkdir(parents=True)
    (folder / "mocap" / "test_chain.bvh").write_bytes(content)
    monkeypatch.setenv(data.DATA_ENV_VAR, str(folder))
    registry = {"test_chain": entry_for(content)}
    assert clip_path("test_chain", registry=registry, download=False) == folder / "mocap" / "test_chain.bvh"
    # The folder may also hold the files directly.
    monkeypatch.setenv(data.DATA_ENV_VAR, str(folder / "mocap"))
    assert clip_path("test_chain", registry=registry, download=False) == folder / "mocap" / "test_chain.bvh"


def test_shared_folder_beside_the_checkout_is_the_fallback(isolated, content):
    (isolated / "mocap").mkdir(parents=True)
    (isolated / "mocap" / "test_chain.bvh").write_bytes(content)
    path = clip_path("test_chain", registry={"test_chain": entry_for(content)}, download=False)
    assert path == isolated / "mocap" / "test_chain.bvh"


def test_missing_clip_says_where_it_looked(isolated, tmp_path, content):
    with pytest.raises(ClipNotFoundError) as info:
        clip_path("test_chain", registry={"test_chain": entry_for(content)}, download=False, cache=tmp_path / "cache")
    message = str(info.value)
    assert str(isolated / "mocap" / "test_chain.bvh") in message
    assert "beside the checkout" in message
    assert str(tmp_path / "cache" / "test_chain.bvh") in message
    assert "downloading disabled" in message


def test_missing_clip_with_scabench_data_names_the_variable(tmp_path, monkeypatch, content):
    monkeypatch.setenv(data.DATA_ENV_VAR, str(tmp_path / "nowhere"))
    with pytest.raises(ClipNotFoundError, match=r"\$SCABENCH_DATA"):
        clip_path("test_chain", registry={"test_chain": entry_for(content)}, download=False, cache=tmp_path / "c")


def test_local_copy_with_wrong_checksum_is_an_error(tmp_path, monkeypatch, content):
    (tmp_path / "mocap").mkdir()
    bad = tmp_path / "mocap" / "test_chain.bvh"
    bad.write_bytes(content.replace(b"Frames: 5", b"Frames: 4"))
    monkeypatch.setenv(data.DATA_ENV_VAR, str(tmp_path))
    entry = entry_for(content)
    with pytest.raises(ChecksumError) as info:
        clip_path("test_chain", registry={"test_chain": entry}, download=True, cache=tmp_path / "cache")
    message = str(info.value)
    assert str(bad) in message and entry.sha256 in message
    assert hashlib.sha256(bad.read_bytes()).hexdigest() in message
    assert not (tmp_path / "cache").exists()  # a damaged local copy is never silently replaced


def test_download_from_a_file_url_into_the_cache(isolated, tmp_path, content):
    source = tmp_path / "upstream" / "chain_upstream.bvh"
    source.parent.mkdir()
    source.write_bytes(content)
    registry = {"test_chain": entry_for(content, url=source.as_uri())}
    cache = tmp_path / "cache"
    path = clip_path("test_chain", registry=registry, cache=cache)
    assert path == cache / "test_chain.bvh"
    assert path.read_bytes() == content
    source.unlink()  # the second call is served from the cache
    assert clip_path("test_chain", registry=registry, cache=cache) == path
    clip = load_clip("test_chain", registry=registry, cache=cache)
    assert clip.name == "test_chain" and clip.n_frames == 5


def test_download_with_wrong_checksum_is_rejected(isolated, tmp_path, content):
    source = tmp_path / "upstream.bvh"
    source.write_bytes(content + b"\n")
    registry = {"test_chain": entry_for(content, url=source.as_uri())}
    with pytest.raises(ChecksumError, match="sha256"):
        clip_path("test_chain", registry=registry, cache=tmp_path / "cache")
    assert not (tmp_path / "cache" / "test_chain.bvh").exists()


def test_https_download_goes_through_pooch_with_the_registered_hash(isolated, tmp_path, content, monkeypatch):
    calls = []

    def fake_downloader(url, output_file, pooch_instance):
        calls.append(url)
        Path(output_file).write_bytes(content)

    entry = entry_for(content)
    path = clip_path("test_chain", registry={"test_chain": entry}, cache=tmp_path / "cache", downloader=fake_downloader)
    assert calls == [entry.url]
    assert path.read_bytes() == content


def test_failed_download_lists_the_places_tried(isolated, tmp_path, content):
    def offline(url, output_file, pooch_instance):
        raise OSError("network is unreachable")

    with pytest.raises(ClipNotFoundError) as info:
        clip_path("test_chain", registry={"test_chain": entry_for(content)}, cache=tmp_path / "c", downloader=offline)
    assert "network is unreachable" in str(info.value)
    assert "example.invalid" in str(info.value)


def test_frame_count_is_checked_on_load(tmp_path, monkeypatch, content):
    (tmp_path / "mocap").mkdir()
    (tmp_path / "mocap" / "test_chain.bvh").write_bytes(content)
    monkeypatch.setenv(data.DATA_ENV_VAR, str(tmp_path))
    registry = {"test_chain": entry_for(content, frames=6)}
    with pytest.raises(ValueError, match="5 frames, cases/clips.toml says 6"):
        load_clip("test_chain", registry=registry, download=False)


def test_any_bvh_path_resolves_and_unknown_names_fail(tmp_path):
    assert resolve_clip(CHAIN) == CHAIN
    assert load_clip(str(CHAIN)).name == "chain"
    with pytest.raises(ClipNotFoundError, match="neither a registered clip"):
        resolve_clip("no_such_clip")
    with pytest.raises(KeyError, match="registered clips"):
        clip_path("no_such_clip")


def test_registry_matches_sources_md():
    """The registry's checksums and upstream URLs are those of shared/data/mocap/SOURCES.md."""
    registry = load_clip_registry()
    assert set(registry) == {
        "cmu_94_01_indian_dance",
        "cmu_05_20_modern_dance",
        "cmu_131_01_start_walk_stop",
        "cmu_131_03_start_hop_stop",
        "cmu_05_03_modern_dance",
    }
    sources = data.REPO_ROOT.parent / "shared" / "data" / "mocap" / "SOURCES.md"
    if not sources.is_file():
        pytest.skip("SOURCES.md not available")
    text = sources.read_text()
    for entry in registry.values():
        row = next(line for line in text.splitlines() if line.startswith(f"| {entry.filename} |"))
        assert entry.sha256 in row
        assert f"{entry.frames} @ 120 fps" in row
        assert re.fullmatch(r"https://raw\.githubusercontent\.com/[\w.-]+/[\w.-]+/[0-9a-f]{40}/.+\.bvh", entry.url)
        repo, commit = entry.url.split("/")[3:5], entry.url.split("/")[5]
        assert unquote(entry.url.rsplit("/", 1)[1]) in text
        assert f"{'/'.join(repo)} @ {commit}" in text
    assert registry["cmu_05_20_modern_dance"].first_frame == 1
    assert registry["cmu_05_03_modern_dance"].first_frame == 1


def test_registry_validation_names_the_field(tmp_path):
    path = tmp_path / "clips.toml"
    path.write_text('[clips.x]\nfile = "a.bvh"\nsha256 = "abc"\nurl = "https://h/a.bvh"\nframes = 3\nfps = 120\n')
    with pytest.raises(ValueError, match=r"clips\.x\.sha256: expected 64 hex digits"):
        load_clip_registry(path)
    path.write_text(f'[clips.x]\nfile = "a.bvh"\nsha256 = "{"0" * 64}"\nurl = "ftp://h/a.bvh"\nframes = 3\nfps = 120\n')
    with pytest.raises(ValueError, match=r"clips\.x\.url"):
        load_clip_registry(path)


def test_credit_line():
    assert CMU_CREDIT == (
        "The data used in this project was obtained from mocap.cs.cmu.edu. "
        "The database was created with funding from NSF EIA-0196217."
    )


def test_dance_cli_reports_a_missing_clip_without_a_traceback(monkeypatch, capsys):
    import scabench.motion.dance_units
    from scabench import cli

    def missing(clip, *args, **kwargs):
        raise ClipNotFoundError(f"clip {clip} not found; looked in: /nowhere")

    monkeypatch.setattr(scabench.motion.dance_units, "run_dance", missing)
    assert cli.main(["dance", "--clip", "cmu_94_01_indian_dance", "--out", "/tmp/unused"]) == 2
    err = capsys.readouterr().err
    assert "scabench: error: clip cmu_94_01_indian_dance not found" in err and "Traceback" not in err
