"""The console's server (files, MIME types, no path traversal, the cursor filters it serves),
CLI errors and recording reader."""

import hashlib
import http.client
import json
import socket
import threading
from contextlib import contextmanager
from dataclasses import asdict, replace

import numpy as np
import pytest

from jenkins_env.commands import console as console_command
from jenkins_env.console import server as console_server
from jenkins_env.console.recording import RECORDING_FORMAT, load_recording
from jenkins_env.console.server import (
    CONSOLE_DIR,
    ORT_DIR,
    ConsoleServer,
    pinned_ort_version,
    resolve_inside,
)
from jenkins_env.errors import DataError
from jenkins_env.filters import PAPER_DECAY


@contextmanager
def running(models_dir, ort_dir):
    srv = ConsoleServer(("127.0.0.1", 0), models_dir, ort_dir=ort_dir)
    thread = threading.Thread(target=srv.serve_forever, args=(0.05,), daemon=True)
    thread.start()
    try:
        yield srv
    finally:
        srv.shutdown()
        srv.server_close()


def get(srv, path, method="GET"):
    conn = http.client.HTTPConnection(*srv.server_address[:2], timeout=60)  # a busy-CPU ceiling
    conn.request(method, path)  # sent as written: no client-side normalisation of ../
    response = conn.getresponse()
    body = response.read()
    conn.close()
    return response.status, response.getheader("Content-Type"), body


@pytest.fixture
def dirs(tmp_path):
    models = tmp_path / "models"
    models.mkdir()
    for name in ("encoder.onnx", "decoder.onnx"):
        (models / name).write_bytes(b"\x08\x01")
    (models / "encoder.json").write_text('{"n_units": 4}')
    (models / "decoder.json").write_text('{"n_units": 4}')
    ort = tmp_path / "ort"
    ort.mkdir()
    (ort / "ort.wasm.min.mjs").write_text("export {};")
    (ort / "ort-wasm-simd-threaded.wasm").write_bytes(b"\0asm")
    (tmp_path / "secret.txt").write_text("outside")
    return models, ort


def test_serves_page_models_and_runtime_with_their_mime_types(dirs):
    with running(*dirs) as srv:
        status, mime, body = get(srv, "/")
        assert status == 200 and mime.startswith("text/html") and b"app.js" in body
        assert get(srv, "/static/app.js")[1].startswith("text/javascript")
        assert get(srv, "/static/style.css")[1].startswith("text/css")
        assert get(srv, "/ort/ort.wasm.min.mjs")[1].startswith("text/javascript")
        assert get(srv, "/ort/ort-wasm-simd-threaded.wasm")[1] == "application/wasm"
        assert get(srv, "/models/encoder.json")[:2] == (200, "application/json")
        status, mime, body = get(srv, "/models/encoder.onnx", method="HEAD")
        assert (status, mime, body) == (200, "application/octet-stream", b"")


@pytest.mark.parametrize(
    "path",
    [
        "/static/../server.py",
        "/static/%2e%2e/server.py",
        "/static/%2E%2E%2fserver.py",
        "/models/../secret.txt",
        "/models/%2e%2e/secret.txt",
        "/models/..%2fsecret.txt",
        "/models/./encoder.json",
        "/models//encoder.json",
        "/ort/..%5c..%5csecret.txt",
        "/../secret.txt",
        "/%2e%2e/secret.txt",
        "/server.py",
        "/etc/passwd",
        "/static/",
        "/models",
        "/models/missing.onnx",
        "/node_modules/onnxruntime-web/package.json",
    ],
)
def test_paths_outside_the_served_folders_are_404(dirs, path):
    with running(*dirs) as srv:
        assert get(srv, path)[0] == 404


def test_symlink_out_of_the_models_folder_is_404(dirs, tmp_path):
    models, _ = dirs
    (models / "link.json").symlink_to(tmp_path / "secret.txt")
    with running(*dirs) as srv:
        assert get(srv, "/models/link.json")[0] == 404


def test_resolve_inside_rejects_escapes(tmp_path):
    (tmp_path / "a.txt").write_text("x")
    assert resolve_inside(tmp_path, "a.txt") == (tmp_path / "a.txt").resolve()
    for bad in ("../a.txt", "x/../a.txt", "", "a.txt/", "\x00", "..\\a.txt"):
        assert resolve_inside(tmp_path, bad) is None


def test_status_reports_missing_runtime_and_models(tmp_path):
    with running(tmp_path, tmp_path / "no-ort") as srv:
        status = json.loads(get(srv, "/status.json")[2])
    assert status["ort_installed"] is False and status["ort_dir"] == str(tmp_path / "no-ort")
    assert status["install_command"].startswith("pip install ")
    assert status["missing_models"] == [
        "encoder.onnx",
        "encoder.json",
        "decoder.onnx",
        "decoder.json",
    ]


def test_status_serves_the_cursor_filter_the_env_steps_and_the_papers(dirs):
    """The page's filters come from the env: its default filter as the env builds it (bounded to
    the follower's reach plane), and the paper's with the same bounds."""
    import gymnasium as gym

    import jenkins_env  # noqa: F401 - registers the env

    env = gym.make("JenkinsReach-v0", encoder="analytic")
    stepped = env.unwrapped.loop.cursor_filter.config
    action_limit = env.unwrapped.config.action_limit
    env.close()
    with running(*dirs) as srv:
        served = json.loads(get(srv, "/status.json")[2])["cursor_filters"]
    assert served["default"] == "env"
    paper = replace(stepped, decay=PAPER_DECAY, smoothing_s=0.0)
    for name, config in {"env": stepped, "paper": paper}.items():
        expected = {**asdict(config), "alpha": config.alpha, "action_limit": action_limit}
        assert served["presets"][name] == pytest.approx(expected, rel=1e-15), name


VENDORED = ("ort.wasm.min.mjs", "ort-wasm-simd-threaded.mjs", "ort-wasm-simd-threaded.wasm")


def test_every_file_the_page_loads_is_served_from_the_package(page_urls):
    """The default server needs nothing but the installed package: no npm, no node_modules."""
    urls = page_urls
    assert {"/static/app.js", "/static/model.js", "/static/favicon.svg"} <= set(urls)
    with running(console_server.default_models_dir(), ORT_DIR) as srv:
        mimes = {}
        for url in urls:
            status, mimes[url], body = get(srv, url)
            assert status == 200 and body, url
        status = json.loads(get(srv, "/status.json")[2])
    assert mimes["/favicon.ico"] == mimes["/static/favicon.svg"] == "image/svg+xml"
    assert status["ort_installed"] and status["missing_models"] == []
    assert "node_modules" not in status["ort_dir"]


def test_vendored_onnxruntime_web_is_the_pinned_release_unmodified():
    version = pinned_ort_version()
    assert ORT_DIR.name == f"onnxruntime-web-{version}"
    package = json.loads((CONSOLE_DIR / "package.json").read_text())
    assert package["dependencies"]["onnxruntime-web"] == version
    sums = dict(
        reversed(line.split()) for line in (ORT_DIR / "SHA256SUMS").read_text().splitlines()
    )
    assert sorted(sums) == sorted(VENDORED)
    for name, digest in sums.items():
        assert hashlib.sha256((ORT_DIR / name).read_bytes()).hexdigest() == digest, name
    assert {p.name for p in ORT_DIR.iterdir()} == {
        *VENDORED,
        "SHA256SUMS",
        "LICENSE",
        "ThirdPartyNotices.txt",
        "README.md",
    }
    assert "MIT License" in (ORT_DIR / "LICENSE").read_text()
    assert f"onnxruntime-web {version}" in (ORT_DIR / "README.md").read_text()
    dist = CONSOLE_DIR / "node_modules" / "onnxruntime-web" / "dist"
    if dist.is_dir():  # a developer's `npm ci`: the lock and the vendored copy agree
        for name in VENDORED:
            assert (dist / name).read_bytes() == (ORT_DIR / name).read_bytes(), name


def test_cli_refuses_a_missing_models_folder(tmp_path, capsys):
    code = console_command.main(
        ["--models", str(tmp_path / "nope"), "--json"], prog="jenkins console"
    )
    out = capsys.readouterr()
    assert code == 1
    assert "jenkins export-onnx" in json.loads(out.out.strip().splitlines()[-1])["error"]


def test_cli_reports_a_busy_port(tmp_path, capsys):
    with socket.socket() as busy:
        busy.bind(("127.0.0.1", 0))
        busy.listen()
        port = busy.getsockname()[1]
        code = console_command.main(
            ["--models", str(tmp_path), "--port", str(port)], prog="jenkins console"
        )
    assert code == 1
    assert "another --port" in capsys.readouterr().err


def recording_dict(n_bins=3, n_units=4):
    return {
        "format": RECORDING_FORMAT,
        "bin_s": 0.02,
        "n_units": n_units,
        "seed": 7,
        "max_speed_m_s": 0.6,
        "cursor_filter": {"name": "env", "decay": 1.0, "smoothing_s": 0.1, "gain": 1.0},
        "lookahead": "constant",
        "t_s": [0.02 * (i + 1) for i in range(n_bins)],
        "wall_time_ms": [20.0 * i for i in range(n_bins)],
        "spikes": [[i % 3] * n_units for i in range(n_bins)],
        "joystick_velocity": [[0.1, 0.0]] * n_bins,
        "decoded_velocity": [[0.05, 0.01]] * n_bins,
        "cursor_position": [[0.0, 0.0]] * n_bins,
        "temperature": [1.0] * n_bins,
    }


def test_load_recording_gives_arrays(tmp_path):
    path = tmp_path / "rec.json"
    path.write_text(json.dumps(recording_dict()))
    rec = load_recording(path)
    assert rec["spikes"].shape == (3, 4) and rec["spikes"].dtype == np.int64
    assert rec["joystick_velocity"].shape == (3, 2)
    np.savez(tmp_path / "rec.npz", **rec)  # the documented NPZ conversion works
    assert np.load(tmp_path / "rec.npz")["spikes"].sum() == rec["spikes"].sum()


@pytest.mark.parametrize(
    "field, value, message",
    [
        ("format", "other", "is not a"),
        ("spikes", [[0, 0]] * 3, "spikes has shape"),
        ("decoded_velocity", None, "lacks decoded_velocity"),
    ],
)
def test_load_recording_rejects_bad_files(tmp_path, field, value, message):
    raw = recording_dict()
    raw[field] = value
    if value is None:
        del raw[field]
    path = tmp_path / "rec.json"
    path.write_text(json.dumps(raw))
    with pytest.raises(DataError, match=message):
        load_recording(path)


def test_load_recording_rejects_non_json(tmp_path):
    path = tmp_path / "rec.json"
    path.write_text("{not json")
    with pytest.raises(DataError, match="not a readable"):
        load_recording(path)
