"""Dask preload for the local cluster's workers: Ctrl-C is the client's to handle.

A terminal's Ctrl-C reaches every process of its group; the client cancels the tasks and
closes the cluster, so the worker processes ignore SIGINT instead of dying mid-write with a
traceback each.
"""

from __future__ import annotations

import signal
import threading

if threading.current_thread() is threading.main_thread():
    signal.signal(signal.SIGINT, signal.SIG_IGN)
