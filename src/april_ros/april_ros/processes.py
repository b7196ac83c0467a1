"""Ending the child processes a program started: only those, by their process ids.

Pure Python (subprocess). SIGTERM to each that still runs, then up to ``wait`` s for it
to end; one that ignores it is killed, and the caller told which.
"""

import subprocess


def end_processes(processes, wait: float = 10.0) -> list:
    """End ``processes`` (``{name: Popen}``, or a sequence of Popen named by their pid).

    Parameters
    ----------
    processes : dict or sequence of subprocess.Popen
    wait : float
        How long each is given to end after SIGTERM (s).

    Returns
    -------
    list of (str, subprocess.Popen)
        Those that ignored SIGTERM and were killed, with their names.
    """
    named = dict(processes) if isinstance(processes, dict) else {
        str(p.pid): p for p in processes}
    for proc in named.values():
        if proc.poll() is None:
            proc.terminate()
    killed = []
    for name, proc in named.items():
        try:
            proc.wait(wait)
        except subprocess.TimeoutExpired:
            proc.kill()
            proc.wait()
            killed.append((name, proc))
    return killed
