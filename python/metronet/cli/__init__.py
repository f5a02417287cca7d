"""The `metronet` command line: one module per command, registered in
`COMMANDS`. Calls only the public API and the adapters. Exit status: 0 done,
2 bad input, 3 the data cannot determine the answer, 4 an optional extra is
missing."""
# Layer rule: imports the API (metronet.*) and the adapters (io, documents,
# cad, simulate), never metronet._core.

from __future__ import annotations

import argparse
import sys
import traceback
from typing import List, Optional

from ..errors import MetronetError
from . import adjust, batch, demo, export, importing, plan, pose, simulate, template, transform

#: Every command, in the order `--help` lists them.
COMMANDS = (demo, template, adjust, plan, simulate, pose, transform, importing, export, batch)


def parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="metronet", description="Large-scale dimensional metrology.")
    p.add_argument("--version", action="version", version=_version())
    sub = p.add_subparsers(dest="command", required=True)
    for command in COMMANDS:
        command.register(sub)
    return p


def _version() -> str:
    from .. import __version__

    return f"metronet {__version__}"


def _terminated(signum, frame) -> None:
    """SIGTERM as an exception, so that a run stopped while it writes
    removes its temporary files on the way out."""
    raise SystemExit(128 + signum)


def main(argv: Optional[List[str]] = None) -> int:
    import signal
    import threading

    args = parser().parse_args(argv)
    if threading.current_thread() is threading.main_thread():
        signal.signal(signal.SIGTERM, _terminated)
    try:
        return args.run(args)
    except MetronetError as e:
        print(f"metronet: error: {e}", file=sys.stderr)
        return e.exit_code
    except KeyboardInterrupt:
        return 130
    except BrokenPipeError:
        # Output piped into a program that stopped reading (head, less).
        sys.stderr.close()
        return 0
    except OSError as e:  # the machine's, not the data's: a full disk, a file over Excel's limits
        print(f"metronet: error: {e}", file=sys.stderr)
        return 1
    except Exception:
        traceback.print_exc()
        print("metronet: internal error; please report it with the traceback above", file=sys.stderr)
        return 1


if __name__ == "__main__":
    sys.exit(main())
