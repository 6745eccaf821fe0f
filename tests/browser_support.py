"""Headless Chromium for the browser tests (tests/test_browser.py, tests/test_site.py).

The browser is Debian's ``chromium`` package (``apt-get install chromium``), driven by the pinned
``playwright`` wheel, which carries its own driver: no ``playwright install``, nothing downloaded.
Set ``RLCOURSE_CHROMIUM`` to use another Chromium binary. Where neither is there, the tests skip
and say what to install.
"""

from __future__ import annotations

import contextlib
import os
import shutil
import socket
from collections.abc import Iterator
from pathlib import Path
from urllib.parse import urlsplit

import pytest

# Debian's /usr/bin/chromium is a shell launcher around this binary; either works.
CHROMIUM_CANDIDATES = ("/usr/lib/chromium/chromium", "/usr/bin/chromium", "/usr/bin/chromium-browser")

# Quiet, offline, headless: no Google services (this network refuses them), software WebGL through
# SwiftShader for the Rerun viewer, videos that play without a click, and --no-sandbox (as root).
CHROMIUM_ARGS = [
    "--no-sandbox",
    "--disable-background-networking",
    "--disable-component-update",
    "--disable-sync",
    "--disable-default-apps",
    "--disable-domain-reliability",
    "--disable-breakpad",
    "--no-first-run",
    "--no-default-browser-check",
    "--disable-quic",
    "--metrics-recording-only",
    "--use-angle=swiftshader",
    "--enable-unsafe-swiftshader",
    "--ignore-gpu-blocklist",
    "--autoplay-policy=no-user-gesture-required",
]

LOCAL_HOSTS = {"127.0.0.1", "localhost", "::1", "[::1]"}

INSTALL_HINT = ("install Debian's Chromium (`apt-get install -y chromium`, as .ci/run does) "
                "and the pinned requirements (`pip install -r environment.txt`, for playwright)")


def chromium_path() -> str | None:
    """The Chromium binary to drive, or None when none is installed."""
    chosen = os.environ.get("RLCOURSE_CHROMIUM")
    if chosen:
        return chosen if Path(chosen).is_file() else None
    for candidate in CHROMIUM_CANDIDATES:
        if Path(candidate).is_file() and os.access(candidate, os.X_OK):
            return candidate
    return shutil.which("chromium")


def require_browser() -> str:
    """The Chromium binary's path; skips the calling test, saying what to install, where it is missing."""
    path = chromium_path()
    if path is None:
        chosen = os.environ.get("RLCOURSE_CHROMIUM")
        where = (f"RLCOURSE_CHROMIUM={chosen} is not a file" if chosen
                 else f"none of {', '.join(CHROMIUM_CANDIDATES)} and no chromium on PATH")
        pytest.skip(f"no Chromium for the browser tests ({where}): {INSTALL_HINT}")
    try:
        import playwright.sync_api  # noqa: F401
    except ImportError:
        pytest.skip(f"the playwright package is not installed: {INSTALL_HINT}")
    return path


@contextlib.contextmanager
def chromium_browser(**launch_options) -> Iterator:
    """A headless Chromium (playwright ``Browser``), closed on exit; skips the test where none is installed."""
    path = require_browser()
    from playwright.sync_api import sync_playwright

    with sync_playwright() as playwright:
        browser = playwright.chromium.launch(executable_path=path, headless=True, args=CHROMIUM_ARGS,
                                             **launch_options)
        try:
            yield browser
        finally:
            browser.close()


class RequestLog:
    """Every request a page makes (HTTP and WebSocket), to check which hosts it reached."""

    def __init__(self, page) -> None:
        self.urls: list[str] = []
        page.on("request", lambda request: self.urls.append(request.url))
        page.on("websocket", lambda websocket: self.urls.append(websocket.url))

    def foreign(self, allowed_hosts: set[str] = frozenset()) -> list[str]:
        """The URLs that went to a host other than this machine's loopback or ``allowed_hosts``."""
        out = []
        for url in self.urls:
            parts = urlsplit(url)
            if parts.scheme in ("data", "blob", "about", "file", "chrome-extension"):
                continue
            host = parts.hostname or ""
            if host in LOCAL_HOSTS or host.startswith("127.") or host in allowed_hosts:
                continue
            out.append(url)
        return out


def free_port() -> int:
    """A TCP port on 127.0.0.1 that nothing listens on now."""
    with socket.socket() as sock:
        sock.bind(("127.0.0.1", 0))
        return sock.getsockname()[1]


def screenshot_dir() -> Path:
    """runs/browser_tests/ in the repository (git-ignored): screenshots for people to look at."""
    folder = Path(__file__).resolve().parent.parent / "runs" / "browser_tests"
    folder.mkdir(parents=True, exist_ok=True)
    return folder


def image_stats(png: bytes) -> dict:
    """Facts about a screenshot: size, spread of its pixels, distinct colours, bright/coloured share, red pixels."""
    import io

    import numpy as np
    from PIL import Image

    pixels = np.asarray(Image.open(io.BytesIO(png)).convert("RGB")).astype(np.int16)
    flat = pixels.reshape(-1, 3)
    saturation = flat.max(axis=1) - flat.min(axis=1)
    below_bar = pixels[40:].reshape(-1, 3)  # without a viewer's top bar (its orange warning text)
    red, green, blue = below_bar[:, 0], below_bar[:, 1], below_bar[:, 2]
    return {
        "shape": pixels.shape,
        "std": float(flat.std(axis=0).max()),
        "colours": int(len(np.unique(flat[:: max(1, len(flat) // 50000)], axis=0))),
        "bright_share": float((flat.min(axis=1) > 150).mean()),
        "coloured_share": float((saturation > 60).mean()),
        "red_pixels": int(((red > 100) & (red > 1.8 * green) & (red > 1.8 * blue)).sum()),
    }


# A sitecustomize.py for the Python processes a test starts (JupyterLab and its kernels, through PYTHONPATH):
# every connection or name lookup of a host other than this machine's is written to RLCOURSE_NET_LOG, and then
# goes on as it would (refused, on a machine without a network).
NETWORK_GUARD = '''
import os, socket

_log_path = os.environ.get("RLCOURSE_NET_LOG")
_LOCAL = ("127.", "::1", "localhost", "0.0.0.0")
_OWN_NAME = socket.gethostname()  # this machine's own name is this machine


def _note(what, host):
    host = str(host)
    if _log_path and host and not host.startswith(_LOCAL) and host.split(".")[0] != _OWN_NAME.split(".")[0] \
            and "/" not in host:
        with open(_log_path, "a") as log:
            log.write(f"{os.getpid()} {what} {host}\\n")


_getaddrinfo = socket.getaddrinfo


def getaddrinfo(host, *args, **kwargs):
    _note("lookup", host if host is not None else "")
    return _getaddrinfo(host, *args, **kwargs)


socket.getaddrinfo = getaddrinfo
for _name in ("connect", "connect_ex"):
    _original = getattr(socket.socket, _name)

    def _wrapped(self, address, _original=_original, _name=_name):
        if isinstance(address, tuple) and self.family in (socket.AF_INET, socket.AF_INET6):
            _note(_name, address[0])
        return _original(self, address)

    setattr(socket.socket, _name, _wrapped)
'''


def network_guard(folder: Path) -> tuple[dict, Path]:
    """Environment variables under which the Python processes a test starts log their requests off the
    machine (see :data:`NETWORK_GUARD`), and the log's path (absent while none was made)."""
    folder.mkdir(parents=True, exist_ok=True)
    (folder / "sitecustomize.py").write_text(NETWORK_GUARD)
    log = folder / "network.log"
    path = os.pathsep.join(p for p in (str(folder), os.environ.get("PYTHONPATH", "")) if p)
    return {"PYTHONPATH": path, "RLCOURSE_NET_LOG": str(log)}, log
