"""``cosim serve``: the browser workbench (cosim/serve/), registered as a command module."""
from __future__ import annotations

import secrets
import sys


def add_parser(sub) -> None:
    p = sub.add_parser("serve", help="a browser workbench: choose, run, watch and steer "
                                     "scenarios live")
    p.add_argument("--host", default="127.0.0.1",
                   help="address to bind (default %(default)s; any other needs the token "
                        "printed in the URL)")
    p.add_argument("--port", type=int, default=8765, help="port (default %(default)s; 0: any)")
    p.add_argument("--controllers", metavar="DIR", action="append", default=[],
                   help="a folder of controller FMUs the page may choose from (repeatable)")
    p.add_argument("--out", "-o", default="results/serve", metavar="DIR",
                   help="where every run is kept (default: %(default)s)")
    p.add_argument("--token", action="store_true",
                   help="require a token (printed in the URL) on loopback too, as on any "
                        "other address: for a machine shared with others")
    p.add_argument("--workers", type=int, default=None, metavar="N",
                   help="runs stepped at once (default: the cores); more are queued")
    p.add_argument("--python-fmus", action="store_true",
                   help="run the PythonFMU builds instead of the native ones")
    p.set_defaults(func=run)


def run(args) -> int:
    from cosim.serve.app import serve
    return serve(host=args.host, port=args.port, controllers=args.controllers, out=args.out,
                 native=not args.python_fmus, stream=sys.stdout,
                 token=secrets.token_urlsafe(18) if args.token else None,
                 workers=args.workers)
