"""Entry point of a helper process: ``python -m pedsem_ros.core.helper_main CONN_FD LIFE_FD NAME``.

Started by :class:`pedsem_ros.core.processes.HelperProcess`: it ignores SIGINT, ends when the
parent's end of its life line closes (the parent ended, or was killed), and serves jobs on the
connection until the parent closes it.
"""
from __future__ import annotations

import os
import signal
import sys
import threading
from multiprocessing.connection import Connection

from pedsem_ros.core.processes import serve


def _end_with_parent(life_line: int) -> None:
    """Nothing is ever written to the life line: its read returns at the parent's end."""
    while os.read(life_line, 1):
        pass
    os._exit(0)


def main(argv: list[str]) -> int:
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    conn, life_line = int(argv[1]), int(argv[2])
    threading.Thread(target=_end_with_parent, args=(life_line,), name='end_with_parent', daemon=True).start()
    serve(Connection(conn))
    return 0


if __name__ == '__main__':
    sys.exit(main(sys.argv))
