"""The tasks: what a trial asks of the observer, one module each, found by name here.

Each module defines one `quadprobe.session.task.Task` (its instructions, its trial through the
session's public interface, its record layout, the units its schedule orders, and what a
resume re-checks of its rows) and names it `TASK`. The runner, the readers and the command line
look a task up with `task_of(exp.design.task)`; the session core never imports a task.
"""

from __future__ import annotations

from quadprobe.session.records import Layout
from quadprobe.session.task import Task
from quadprobe.tasks import depth_pairs, gauge, shape_index, shape_setting, slant_2afc

#: Every task by its `design.task` name, in the order the command line lists them.
TASKS: dict[str, Task] = {
    t.name: t
    for t in (
        gauge.TASK,
        depth_pairs.TASK,
        shape_index.TASK,
        slant_2afc.TASK,
        shape_setting.TASK,
    )
}


def task_of(name: str) -> Task:
    """Return the task of a `design.task` name (the schema admits only these)."""
    try:
        return TASKS[name]
    except KeyError:
        raise ValueError(f"no task {name!r}; the tasks are {', '.join(TASKS)}") from None


#: Every layout of every task's session files: what the readers know (the gauge's first).
LAYOUTS: tuple[Layout, ...] = tuple(lay for t in TASKS.values() for lay in t.layouts)
