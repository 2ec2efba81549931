"""How a ``formation`` process ends: SIGTERM cleans up like Ctrl-C, and children die with their parent.

``formation run --transport mavlink`` starts the bridge and the agents in sessions of their
own. Before this, SIGTERM or SIGKILL to the run left them all running with their ports held
(in free run, still alive 60 s later), and only SIGINT cleaned up. Now:

* :func:`terminate_on_sigterm` makes SIGTERM raise :class:`Terminated` (a ``KeyboardInterrupt``)
  in the main thread, so the same ``finally`` blocks run: children stopped, tlogs closed;
* a child started with ``PARENT_PID_ENV`` in its environment watches its parent
  (:func:`die_with_parent`): once it is reparented (the parent died, even by SIGKILL) it
  sends itself SIGTERM, and ends as above. The agents forked by ``formation agent-launcher``
  watch the launcher, which watches the run, and SIGTERM to the launcher goes on to them.
"""

from __future__ import annotations

import os
import signal
import threading
import time

__all__ = ["PARENT_PID_ENV", "Terminated", "terminate_on_sigterm", "die_with_parent"]

PARENT_PID_ENV = "FORMATION_PARENT_PID"
"""The environment variable that names the process a child must not outlive."""


class Terminated(KeyboardInterrupt):
    """SIGTERM arrived: unwind as on Ctrl-C."""


def _raise_terminated(signum, frame) -> None:
    raise Terminated()


def terminate_on_sigterm() -> None:
    """Make SIGTERM raise ``Terminated`` in the main thread (call it from the main thread)."""
    signal.signal(signal.SIGTERM, _raise_terminated)


def die_with_parent(poll_s: float = 0.2) -> threading.Thread | None:
    """If ``PARENT_PID_ENV`` is set, a daemon thread that SIGTERMs this process once that parent is gone."""
    value = os.environ.get(PARENT_PID_ENV)
    if not value or not value.isdigit():
        return None
    parent = int(value)

    def watch() -> None:
        while os.getppid() == parent:
            time.sleep(poll_s)
        os.kill(os.getpid(), signal.SIGTERM)

    if os.getppid() != parent:  # already orphaned before we looked
        os.kill(os.getpid(), signal.SIGTERM)
    thread = threading.Thread(target=watch, name="die-with-parent", daemon=True)
    thread.start()
    return thread
