"""Serve the web app and the files it reads on 127.0.0.1, by byte ranges, with CORS.

The app reads a remote bag by HTTP ranges from another origin; Python's http.server answers
neither ranges nor preflights, hence this handler.
"""

from __future__ import annotations

import http.server
import pathlib
import socket
import threading
import urllib.parse


class Files(http.server.SimpleHTTPRequestHandler):
    """Serve the app at / and the named files under /files/, by ranges, with CORS."""

    app: pathlib.Path
    files: dict[str, pathlib.Path]

    def translate_path(self, path: str) -> str:
        """Map /files/NAME to its file, anything else into the app."""
        rel = urllib.parse.unquote(urllib.parse.urlsplit(path).path)
        if rel.startswith('/files/'):
            found = self.files.get(rel[len('/files/'):])
            return str(found) if found else '/nonexistent'
        target = (self.app / rel.lstrip('/')).resolve()
        return str(target) if target.is_relative_to(self.app) else '/nonexistent'

    def end_headers(self) -> None:
        """Add the CORS and range headers the app's remote-file reader needs."""
        self.send_header('Access-Control-Allow-Origin', '*')
        self.send_header('Access-Control-Allow-Headers', 'Range')
        self.send_header('Access-Control-Expose-Headers',
                         'Content-Range, Content-Length, Accept-Ranges')
        self.send_header('Accept-Ranges', 'bytes')
        super().end_headers()

    def do_OPTIONS(self) -> None:
        """Answer a CORS preflight."""
        self.send_response(204)
        self.end_headers()

    def do_GET(self) -> None:
        """Send a file, or the byte range of it asked for (206)."""
        try:
            self._get()
        except (BrokenPipeError, ConnectionResetError):
            pass   # the app drops a range reader it no longer needs: nothing to answer

    def _get(self) -> None:
        spec = self.headers.get('Range', '')
        path = pathlib.Path(self.translate_path(self.path))
        if not spec.startswith('bytes=') or not path.is_file():
            return super().do_GET()
        size = path.stat().st_size
        first, _, last = spec[len('bytes='):].split(',')[0].partition('-')
        start = int(first) if first else max(0, size - int(last))
        end = min(int(last), size - 1) if first and last else size - 1
        if start >= size or start > end:
            self.send_response(416)
            self.send_header('Content-Range', f'bytes */{size}')
            self.end_headers()
            return
        self.send_response(206)
        self.send_header('Content-Type', self.guess_type(str(path)))
        self.send_header('Content-Range', f'bytes {start}-{end}/{size}')
        self.send_header('Content-Length', str(end - start + 1))
        self.end_headers()
        with open(path, 'rb') as f:
            f.seek(start)
            left = end - start + 1
            while left > 0:
                chunk = f.read(min(left, 1 << 20))
                if not chunk:
                    break
                self.wfile.write(chunk)
                left -= len(chunk)

    def log_message(self, *args) -> None:
        """Keep the requests out of the output."""


def serve(app: pathlib.Path, files: dict[str, pathlib.Path]) -> tuple[str, object]:
    """Serve on a free port of 127.0.0.1; return the base URL and the server."""
    handler = type('Handler', (Files,), {'app': app.resolve(), 'files': files})
    server = http.server.ThreadingHTTPServer(('127.0.0.1', 0), handler)
    server.daemon_threads = True
    threading.Thread(target=server.serve_forever, daemon=True).start()
    return f'http://127.0.0.1:{server.server_address[1]}', server


def free_port() -> int:
    """Return a TCP port free on 127.0.0.1 now."""
    with socket.socket() as s:
        s.bind(('127.0.0.1', 0))
        return s.getsockname()[1]
