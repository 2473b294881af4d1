"""The ``elbowsat replay`` command: a run or a comparison live in meshcat, or as a report page."""

from __future__ import annotations

import argparse
import sys
from typing import Any

from elbowsat._terminal import EXIT_OK

__all__ = ["replay_command"]


def replay_command(args: argparse.Namespace) -> int:
    """``elbowsat replay RUN``: live (until Ctrl-C or SIGTERM) or ``--html FILE``."""
    import signal
    import warnings

    from elbowsat.viz.replay import replay

    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("ignore")
        warnings.simplefilter("always", UserWarning)
        if args.html is not None:
            page = replay(args.run, html=args.html, speed=args.speed, loop=args.loop, mesh=args.mesh)
        else:
            live = replay(args.run, speed=args.speed, loop=args.loop, block=False, mesh=args.mesh, host=args.host)
    for warning in caught:  # missing meshes, a truncated run: one line each
        print(f"elbowsat: warning: {str(warning.message).splitlines()[0]}", file=sys.stderr)
    if args.html is not None:
        size = page.stat().st_size / 1e6
        print(f"wrote {page} ({size:.1f} MB, self-contained): open it in a browser; add #t=2.5 to hold t = 2.5 s")
        return EXIT_OK

    def stop(signum: int, frame: Any) -> None:
        raise KeyboardInterrupt

    signal.signal(signal.SIGTERM, stop)  # `kill` stops the server too, as Ctrl-C does
    try:  # Ctrl-C or kill at any point of the live phase ends it normally, the server stopped
        with live:
            print(f"meshcat: open {live.url} in a browser to watch the replay (Ctrl-C to stop)", flush=True)
            live.wait()
    except KeyboardInterrupt:
        pass
    finally:
        previous = signal.signal(signal.SIGINT, signal.SIG_IGN)  # a second Ctrl-C must not cut the clean-up short
        try:
            live.close()
        finally:
            signal.signal(signal.SIGINT, previous)
    return EXIT_OK
