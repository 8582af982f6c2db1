"""The saved records of a resumable study (`cvpst.compare`'s pairs, `cvpst.sweep`'s cases):
what an interrupted run left is cleaned (`clean_temporaries`), and which records can be
reused and which must be computed is decided by one rule for both (`plan_reuse`). Each
record is written whole (`ocp.files`), the tasks run on `cvpst.executor.run_study`.

A task whose record is absent is computed. A saved record is reused when it asks what the
task asks (its key fields equal); a failed one is computed again when asked differently or
when failed tasks are retried. A successful record that asks something else is *stale*: the
study refuses to mix it with the new results, naming every such record at once (the caller
raises with the list), never overwriting a result silently.
"""
from __future__ import annotations

from pathlib import Path

from cvpst.study_io import differences
from models.scratch import remove

__all__ = ["clean_temporaries", "plan_reuse"]


def clean_temporaries(folder: Path, incomplete=lambda entry: False) -> None:
    """Remove what an interrupted run left in a study's records ``folder``: temporaries
    (``.tmp-*``, files or folders) and the entries ``incomplete(entry)`` names (e.g. a pair
    folder without its pair.json). Run before any task of the study starts."""
    if not Path(folder).is_dir():
        return
    for p in Path(folder).iterdir():
        if p.name.startswith(".tmp-") or incomplete(p):
            remove(p)


def plan_reuse(tasks, saved_of, wanted_of, keys_of, retry_failed: bool, label_of):
    """``(todo, redo, stale)`` of ``tasks``: the tasks to compute (``redo``: those among them
    whose failed record is replaced) and the stale records as readable lines.

    ``saved_of(task)``: the saved record or None (absent); ``wanted_of(task)``: the record
    the task would write (its key fields); ``keys_of(task, saved)``: the fields that must
    agree; ``label_of(task)``: how the record is named in the refusal."""
    todo, redo, stale = [], [], []
    for task in tasks:
        saved = saved_of(task)
        if saved is None:
            todo.append(task)
            continue
        failed = not saved.get("success", False)
        diff = differences(saved, wanted_of(task), keys_of(task, saved))
        if diff and not failed:
            stale.append(f"{label_of(task)}: " + "; ".join(diff))
        elif failed and (diff or retry_failed):  # a failure asked for differently is computed again
            todo.append(task)
            redo.append(task)
    return todo, redo, stale
