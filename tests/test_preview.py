"""Pictures: `meshseq preview` stills, GIFs and error maps, checked on their pixels."""

from __future__ import annotations

import io
import sys

import numpy as np
import pytest

pytest.importorskip("matplotlib", reason="the preview extra (matplotlib) is not installed")
from PIL import Image  # noqa: E402  (matplotlib depends on Pillow)

from meshseq import cli, preview  # noqa: E402
from meshseq_format.errors import InvalidOptionsError, UnavailableError  # noqa: E402
from meshseq_format.model import MeshSequence  # noqa: E402


def sheet(n: int = 12, frames: int = 3) -> MeshSequence:
    """A square sheet in the xy-plane, facing +z, waving along z over the frames."""
    xs, ys = np.meshgrid(np.linspace(-1, 1, n), np.linspace(-1, 1, n))
    base = np.stack([xs.ravel(), ys.ravel(), np.zeros(n * n)], axis=1)
    positions = np.stack([base + [0, 0, 0.2 * t] * np.sin(base[:, :1] * 3) for t in range(frames)])
    quads = [(r * n + c, r * n + c + 1, (r + 1) * n + c + 1, (r + 1) * n + c)
             for r in range(n - 1) for c in range(n - 1)]
    faces = [tri for a, b, c, d in quads for tri in ((a, b, c), (a, c, d))]
    return MeshSequence(positions=positions.astype(np.float32), faces=np.array(faces), fps=10.0)


def pixels(data: bytes) -> np.ndarray:
    return np.asarray(Image.open(io.BytesIO(data)).convert("RGB")).astype(int)


def test_png_has_requested_size_and_draws_the_mesh():
    seq = sheet()
    image = pixels(preview.render_png(seq.positions, seq.faces, [0], preview.PreviewOptions(width=320, height=240,
                                                                                               azimuth=0, elevation=0)))
    assert image.shape == (240, 320, 3)
    drawn = (image < 250).any(axis=2)
    # Seen head-on, the 2x2 sheet fills the middle of the picture; the corners stay white.
    assert drawn[120, 160] and drawn[120, 110] and drawn[100, 200]
    assert not drawn[2, 2] and not drawn[-3, -3]
    assert 0.2 < drawn.mean() < 0.9


def test_error_map_colours_follow_the_errors():
    """Zero error on the sheet's left half, the largest on its right: the map is dark
    (inferno's low end) left and bright right."""
    seq = sheet(n=20)
    errors = np.where(seq.positions[..., 0] > 0, 1.0, 0.0)
    image = pixels(preview.render_png(seq.positions, seq.faces, [0],
                                      preview.PreviewOptions(width=400, height=300, azimuth=0, elevation=0),
                                      errors=errors))
    row = image[150]
    left, right = row[120].sum(), row[250].sum()
    assert left < 120 and right > 400, (row[120], row[250])


def test_error_scale_sets_the_top_of_the_colour_map():
    """Errors of 1 drawn against a scale of 4 sit at inferno's quarter (dark red), not its
    bright top; a scale of 1 gives the same picture as the default (the largest error)."""
    seq = sheet(n=20)
    errors = np.where(seq.positions[..., 0] > 0, 1.0, 0.0)

    def right_half(scale):
        options = preview.PreviewOptions(width=400, height=300, azimuth=0, elevation=0, error_scale=scale)
        return pixels(preview.render_png(seq.positions, seq.faces, [0], options, errors=errors))[150, 250]

    assert right_half(4.0).sum() < 300 < right_half(None).sum()
    assert np.array_equal(right_half(1.0), right_half(None))
    with pytest.raises(InvalidOptionsError):
        preview.PreviewOptions(error_scale=0.0)


def test_gif_has_one_image_per_frame():
    seq = sheet(frames=5)
    data = preview.render_gif(seq.positions, seq.faces, [0, 2, 4], preview.PreviewOptions(width=160, height=120))
    gif = Image.open(io.BytesIO(data))
    assert gif.format == "GIF" and gif.size == (160, 120) and gif.n_frames == 3
    gif.seek(0)
    first = np.asarray(gif.convert("RGB")).astype(int)
    gif.seek(2)
    last = np.asarray(gif.convert("RGB")).astype(int)
    assert np.abs(first - last).sum() > 0  # the sheet moved


@pytest.mark.parametrize("spec, expected", [("3", [3]), ("-1", [9]), ("0,4,8", [0, 4, 8]), ("0:10:4", [0, 4, 8]),
                                            ("::5", [0, 5]), ("8:", [8, 9])])
def test_frame_lists(spec, expected):
    assert preview.parse_frames(spec, 10) == expected


@pytest.mark.parametrize("spec", ["10", "a", "1:2:0", "5:1", "1:2:3:4"])
def test_bad_frame_lists(spec):
    with pytest.raises(InvalidOptionsError):
        preview.parse_frames(spec, 10)


def test_default_frames():
    assert preview.default_frames(10, animated=False) == [0, 3, 6, 9]
    assert preview.default_frames(1, animated=False) == [0]
    assert preview.default_frames(900, animated=True) == list(range(0, 900, 3))


def test_cli_preview_with_error_map(tmp_path, capsys):
    source = tmp_path / "sheet.npz"
    seq = sheet(n=16, frames=4)
    np.savez(source, positions=seq.positions, faces=seq.faces)
    out = tmp_path / "err.png"
    assert cli.main(["preview", str(source), "-o", str(out), "--error", "--bits", "6", "--frames", "1",
                     "--size", "200x150"]) == 0
    assert pixels(out.read_bytes()).shape == (150, 200, 3)
    # The printed maximum is the largest distance a 6-bit grid leaves: at most half a step per axis.
    step = 2.0 / 63
    reported = float(capsys.readouterr().out.rsplit("errors up to ", 1)[1])
    assert 0 < reported <= np.sqrt(3) * step / 2 * 1.001


def test_cli_preview_refuses_bad_requests(tmp_path, capsys):
    source = tmp_path / "sheet.npz"
    seq = sheet()
    np.savez(source, positions=seq.positions, faces=seq.faces)
    stream = tmp_path / "s.msq"
    assert cli.main(["encode", str(source), "-o", str(stream)]) == 0
    capsys.readouterr()
    assert cli.main(["preview", str(source), "-o", str(tmp_path / "x.jpg")]) == 2
    assert cli.main(["preview", str(stream), "-o", str(tmp_path / "x.png"), "--error"]) == 2
    assert cli.main(["preview", str(source), "-o", str(tmp_path / "x.png"), "--frames", "99"]) == 2
    errors = capsys.readouterr().err.strip().splitlines()
    assert len(errors) == 3 and all(line.startswith("meshseq: error:") for line in errors)
    assert "--original" in errors[1] and "99" in errors[2]
    assert not list(tmp_path.glob("x.*"))


def test_cli_preview_of_stream_against_original(tmp_path):
    source = tmp_path / "sheet.npz"
    seq = sheet()
    np.savez(source, positions=seq.positions, faces=seq.faces)
    stream = tmp_path / "s.msq"
    assert cli.main(["encode", str(source), "-o", str(stream), "--bits", "8"]) == 0
    out = tmp_path / "s.gif"
    assert cli.main(["preview", str(stream), "-o", str(out), "--error", "--original", str(source),
                     "--size", "120x90"]) == 0
    assert Image.open(out).n_frames == seq.n_frames


def test_view_says_what_is_missing(tmp_path, capsys, monkeypatch):
    source = tmp_path / "sheet.npz"
    seq = sheet()
    np.savez(source, positions=seq.positions, faces=seq.faces)
    monkeypatch.delenv("DISPLAY", raising=False)
    monkeypatch.delenv("WAYLAND_DISPLAY", raising=False)
    assert cli.main(["view", str(source)]) == 1
    message = capsys.readouterr().err
    assert message.startswith("meshseq: error: 'meshseq view' needs") and len(message.splitlines()) == 1
    with pytest.raises(UnavailableError):
        from meshseq import viewer
        viewer.check_available()


def test_preview_without_matplotlib_says_so(tmp_path, capsys, monkeypatch):
    source = tmp_path / "sheet.npz"
    seq = sheet()
    np.savez(source, positions=seq.positions, faces=seq.faces)
    monkeypatch.setitem(sys.modules, "matplotlib", None)  # makes `import matplotlib` fail
    assert cli.main(["preview", str(source), "-o", str(tmp_path / "x.png")]) == 1
    assert capsys.readouterr().err == "meshseq: error: pictures need matplotlib: pip install 'meshseq[preview]'\n"
    assert not (tmp_path / "x.png").exists()
    with pytest.raises(UnavailableError):
        preview.render_png(seq.positions, seq.faces, [0], preview.PreviewOptions())
