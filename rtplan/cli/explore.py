"""``rtplan explore``: a local web page where a slider re-solves the model exactly."""

from __future__ import annotations

import argparse

from .common import add_model_option, add_output_options, load, read_line


def add_parser(sub) -> None:
    """Add the subcommand to the subparsers ``sub``."""
    p = sub.add_parser(
        "explore", help="a local web page: move a slider, see the exact strategy change",
        description=(
            "Serve a page over the model: sliders and number boxes for its knobs, choice "
            "probabilities, reward terms, gamma and rounds, and a bound on P(stop); every "
            "change re-solves exactly and redraws the value, P(stop), expected rounds and the "
            "strategy map; a session player; the edited model as a model file. Needs the "
            "extra [web]. Stop it with Ctrl-C."))
    add_model_option(p)
    p.add_argument("--host", default="127.0.0.1",
                   help="the address to listen on (default 127.0.0.1: this machine only)")
    p.add_argument("--port", type=int, default=8765, metavar="N", help="default 8765")
    p.add_argument("--no-browser", action="store_true", help="do not open a browser")
    add_output_options(p)
    p.set_defaults(run=run)


def run(args: argparse.Namespace) -> int:
    """Check the options, print where the page is, serve until interrupted."""
    import sys

    from ..explore.server import app, missing_extra
    from ..mdp.errors import check_int
    check_int("port", args.port, 0, 65535)
    model = load(args)
    application = app(model)
    try:
        import uvicorn
    except ImportError:
        raise missing_extra() from None
    url = f"http://{args.host}:{args.port}/"
    if args.json:
        from ..output.jsonout import dumps
        print(dumps({"read": [model.source], "wrote": [], "model": model.name, "url": url}),
              flush=True)
    else:
        print(f"rtplan explore: {read_line(model.source)} (model {model.name}); the page is at "
              f"{url} (Ctrl-C stops it)", flush=True)
    if args.host not in ("127.0.0.1", "localhost", "::1"):
        print(f"rtplan explore: listening on {args.host}: anyone who can reach that address "
              "can use the page", file=sys.stderr)
    server = uvicorn.Server(uvicorn.Config(application, host=args.host, port=args.port,
                                           log_level="warning" if not args.quiet else "error"))
    if not args.no_browser:
        # the server solves the model before it listens: open the page once it does, or a
        # browser that is already running would find nothing there
        import threading
        import time
        import webbrowser

        def open_when_started() -> None:
            while not server.started and not server.should_exit:
                time.sleep(0.05)
            if server.started:
                webbrowser.open(url)
        threading.Thread(target=open_when_started, daemon=True).start()
    server.run()
    return 0
