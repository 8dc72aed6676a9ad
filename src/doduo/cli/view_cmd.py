"""`doduo view SRC DST`: the interactive correspondence viewer (local server or a static page)."""
from __future__ import annotations

import argparse
import sys

from .common import add_max_side_option, add_model_options, add_threads_option, apply_threads, load_model_from_args, port


def _run(args: argparse.Namespace) -> int:
    from doduo.viewer import build_session, make_server, write_static
    from doduo.viewer.server import LOOPBACK

    if not args.static:
        check_listen(args.host, args.port)  # before minutes of inference, not after
    apply_threads(args)
    model = load_model_from_args(args, max_side=args.max_side)
    print(f"running {model.name} on the pair (once) ...", file=sys.stderr)
    session = build_session(model, args.src, args.dst)
    print(f"inference took {session.inference_s:.1f} s", file=sys.stderr)
    if args.static:
        path = write_static(session, args.static)
        print(f"wrote {path} ({path.stat().st_size / 1e6:.2f} MB)")
        return 0
    if args.host not in LOOPBACK:
        print(f"warning: serving on {args.host} exposes the images to the network", file=sys.stderr)
    try:
        server = make_server(session, args.host, args.port, log=None if args.quiet else lambda m: print(m, file=sys.stderr))
    except OSError as exc:  # port in use, address not on this machine, unknown host name
        raise ValueError(f"cannot listen on {args.host}:{args.port} ({exc.strerror or exc}); choose another --port "
                         "(0 = any free port) or --host") from None
    host = f"[{args.host}]" if ":" in args.host else args.host
    print(f"doduo viewer at http://{host}:{server.server_port}/  (Ctrl-C stops)", flush=True)
    try:
        server.serve_forever()
    except KeyboardInterrupt:
        pass
    finally:
        server.server_close()
    return 0


def check_listen(host: str, port: int) -> None:
    """Raise a one-line ValueError unless ``host:port`` can be bound now (port in use, unknown host, ...)."""
    import socket

    try:
        infos = socket.getaddrinfo(host, port, type=socket.SOCK_STREAM)
        family, _, _, _, addr = infos[0]
        with socket.socket(family, socket.SOCK_STREAM) as s:
            s.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)  # as the server itself binds
            s.bind(addr)
    except OSError as exc:  # includes socket.gaierror
        raise ValueError(f"cannot listen on {host}:{port} ({exc.strerror or exc}); choose another --port "
                         "(0 = any free port) or --host") from None


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("view", help="interactive viewer: matches, candidate sets, probabilities (browser)")
    p.add_argument("src", help="source image file")
    p.add_argument("dst", help="target image file (same size)")
    p.add_argument("--port", type=port, default=8765, help="port (0 = any free port); default 8765")
    p.add_argument("--host", default="127.0.0.1", help="address to bind; default 127.0.0.1 (this machine only)")
    p.add_argument("--static", metavar="OUT.html", help="write a self-contained page instead of serving")
    add_model_options(p)
    add_max_side_option(p)
    add_threads_option(p)
    p.add_argument("--quiet", action="store_true", help="do not log requests")
    p.set_defaults(func=_run)
