"""The web console's server (``jenkins console``): the page that runs the encoder in the browser.

The page (``static/``) loads the exported ONNX encoder and decoder (``--models``, default the
shipped ``models/onnx/``) into onnxruntime-web, which this server also serves: the release
files the page loads, vendored unmodified in ``vendor/onnxruntime-web-<version>/`` for the
version ``package-lock.json`` pins, so a plain ``pip install`` needs no npm. Nothing is fetched
from the network at run time.

Only three roots are served, under fixed URL prefixes: ``/static/`` (the page's files),
``/models/`` (the ONNX folder) and ``/ort/`` (the vendored onnxruntime-web); ``/`` is the page,
``/favicon.ico`` its icon and ``/status.json`` says what is installed and which cursor filters
the page offers (:func:`cursor_filters`: the env's, from ``EnvConfig``'s defaults, and the
paper's), so the page holds no copy of their settings. Every other path, and any path whose
decoded form leaves its root (``..``, ``%2e%2e``, symlinks out), is a 404.
"""

from __future__ import annotations

import json
import threading
from dataclasses import asdict, replace
from http import HTTPStatus
from http.server import BaseHTTPRequestHandler, ThreadingHTTPServer
from pathlib import Path
from urllib.parse import unquote, urlsplit

from jenkins_env.envs.config import EnvConfig
from jenkins_env.envs.plant import cursor_limit_m
from jenkins_env.filters import PAPER_DECAY
from jenkins_env.resources import model_path

CONSOLE_DIR = Path(__file__).resolve().parent
STATIC_DIR = CONSOLE_DIR / "static"
MODEL_FILES = ("encoder.onnx", "encoder.json", "decoder.onnx", "decoder.json")

MIME_TYPES = {
    ".html": "text/html; charset=utf-8",
    ".js": "text/javascript; charset=utf-8",
    ".mjs": "text/javascript; charset=utf-8",
    ".css": "text/css; charset=utf-8",
    ".json": "application/json",
    ".map": "application/json",
    ".wasm": "application/wasm",
    ".onnx": "application/octet-stream",
    ".png": "image/png",
    ".svg": "image/svg+xml",
    ".ico": "image/x-icon",
}


def pinned_ort_version() -> str:
    """The onnxruntime-web version that ``package-lock.json`` pins (e.g. ``"1.31.1"``)."""
    lock = json.loads((CONSOLE_DIR / "package-lock.json").read_text())
    return lock["packages"]["node_modules/onnxruntime-web"]["version"]


ORT_DIR = CONSOLE_DIR / "vendor" / f"onnxruntime-web-{pinned_ort_version()}"
"""The vendored onnxruntime-web release files the page loads, served under ``/ort/``."""


DEFAULT_FILTER = "env"
"""The cursor filter the page starts with (``?filter=paper`` picks the other)."""


def cursor_filters() -> dict:
    """The page's cursor filters by name, as JSON: ``env`` (``EnvConfig``'s defaults, bounded to
    the follower's reach plane) and ``paper`` (decay 0.95, no smoothing, same bounds).

    Each holds ``CursorFilterConfig``'s fields (s, m, 1/bin), its ``alpha`` and the env's
    ``action_limit`` (m/s per axis), to which the env clips a decoded velocity before the filter.
    """
    env = EnvConfig()
    settings = env.cursor_filter(cursor_limit_m())
    presets = {"env": settings, "paper": replace(settings, decay=PAPER_DECAY, smoothing_s=0.0)}
    return {
        name: {**asdict(config), "alpha": config.alpha, "action_limit": env.action_limit}
        for name, config in presets.items()
    }


def install_command() -> str:
    """The command that puts back the vendored onnxruntime-web when it is missing."""
    return "pip install --force-reinstall --no-deps jenkins-env"


def default_models_dir() -> Path:
    """The shipped ONNX exports (``models/onnx/`` inside the package)."""
    return model_path("onnx")


def resolve_inside(root: Path, relative: str) -> Path | None:
    """The file ``relative`` (already URL-decoded) names under ``root``, or None if it escapes."""
    parts = relative.split("/")
    if any(part in ("", ".", "..") or "\\" in part or "\x00" in part for part in parts):
        return None
    root = root.resolve()
    candidate = root.joinpath(*parts).resolve()
    if not candidate.is_relative_to(root) or not candidate.is_file():
        return None
    return candidate


class ConsoleServer(ThreadingHTTPServer):
    """The console's HTTP server; ``roots`` maps URL prefixes to the folders served under them."""

    daemon_threads = True

    def __init__(self, address: tuple[str, int], models_dir: Path, ort_dir: Path = ORT_DIR):
        self.models_dir = Path(models_dir)
        self.ort_dir = Path(ort_dir)
        self.roots = {"static": STATIC_DIR, "models": self.models_dir, "ort": self.ort_dir}
        self.cursor_filters = cursor_filters()
        self.requests_served = 0
        self._count_lock = threading.Lock()
        super().__init__(address, ConsoleHandler)

    @property
    def url(self) -> str:
        host, port = self.server_address[:2]
        return f"http://{host}:{port}/"

    def status(self) -> dict:
        """What the page needs to know before it loads anything (shown as errors there)."""
        return {
            "ort_installed": (self.ort_dir / "ort.wasm.min.mjs").is_file(),
            "ort_dir": str(self.ort_dir),
            "install_command": install_command(),
            "models_dir": str(self.models_dir),
            "missing_models": [n for n in MODEL_FILES if not (self.models_dir / n).is_file()],
            "cursor_filters": {"default": DEFAULT_FILTER, "presets": self.cursor_filters},
        }

    def count_request(self) -> None:
        with self._count_lock:
            self.requests_served += 1


class ConsoleHandler(BaseHTTPRequestHandler):
    server: ConsoleServer

    def log_message(self, format, *args):  # noqa: A002 - the base class's name
        """Quiet: the console is interactive, request logs would bury its own messages."""

    def do_HEAD(self):
        self._respond(send_body=False)

    def do_GET(self):
        self._respond(send_body=True)

    def _respond(self, send_body: bool) -> None:
        self.server.count_request()
        path = unquote(urlsplit(self.path).path)
        if path in ("/", "/index.html"):
            self._send_file(STATIC_DIR / "index.html", send_body)
        elif path == "/favicon.ico":  # asked for by browsers that ignore the page's icon link
            self._send_file(STATIC_DIR / "favicon.svg", send_body)
        elif path == "/status.json":
            body = json.dumps(self.server.status()).encode()
            self._send(HTTPStatus.OK, MIME_TYPES[".json"], body, send_body)
        else:
            prefix, _, rest = path.lstrip("/").partition("/")
            root = self.server.roots.get(prefix)
            target = resolve_inside(root, rest) if root is not None and rest else None
            if target is None:
                self._send(HTTPStatus.NOT_FOUND, "text/plain", b"not found\n", send_body)
            else:
                self._send_file(target, send_body)

    def _send_file(self, path: Path, send_body: bool) -> None:
        mime = MIME_TYPES.get(path.suffix.lower(), "application/octet-stream")
        self._send(HTTPStatus.OK, mime, path.read_bytes(), send_body)

    def _send(self, status: HTTPStatus, mime: str, body: bytes, send_body: bool) -> None:
        self.send_response(status)
        self.send_header("Content-Type", mime)
        self.send_header("Content-Length", str(len(body)))
        self.send_header("Cache-Control", "no-store")
        self.send_header("X-Content-Type-Options", "nosniff")
        self.end_headers()
        if send_body:
            self.wfile.write(body)
