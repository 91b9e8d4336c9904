"""Esc for long bakes (issue 21): an operator whose `bake(context)` is a generator — checks and reads, `yield
threaded`, the computation, `yield`, the writes — runs it straight through in `execute` (scripts, the redo panel)
and, from `invoke`, computes in a thread while Blender stays responsive; Esc or right-click cancels with nothing
written. The thread runs numpy only: it reads no Blender data (a bake samples Blender's frames before `yield`), and
its reports wait for the main thread."""

from __future__ import annotations

import ctypes
import threading
from contextlib import contextmanager
from typing import Any, Callable, Generator, Iterator, Optional

import bpy

from ..keyanim_addon.blender import guard
from . import base

CANCEL_EVENTS = {"ESC", "RIGHTMOUSE"}
TIMER_S = 0.1  # how often the modal handler looks at the thread and updates the progress indicator


class Cancelled(BaseException):
    """Raised inside the computing thread on Esc (a BaseException: `except ValueError`/`Exception` let it pass)."""


class Job:
    """One bake's generator driven across threads: `start()` runs the checks here and the computation in a
    thread (or here, when the bake says it reads Blender data), `cancel()` stops it, `finish()` writes."""

    current: "Optional[Job]" = None  # the bake computing now, until finish() (one at a time)
    preparing: "Optional[Job]" = None  # the bake whose checks run now (its `progress` is the job's counter)

    def __init__(self, bake: Generator) -> None:
        self.bake = bake
        self.cancelled = threading.Event()
        self.done, self.total = 0, 1
        self.failure: Optional[str] = None   # a refusal the thread met, reported by the main thread
        self.outcome: Optional[tuple] = None  # ("write", None) | ("result", set) | ("cancelled", None) | ("error", exc)
        self.thread: Optional[threading.Thread] = None

    def step(self, done: int) -> None:
        """The computation's progress callback: counts, and stops the thread once cancelled."""
        self.done = done
        if self.cancelled.is_set():
            raise Cancelled

    def start(self, threaded: bool = True) -> Optional[set]:
        """Run the checks (main thread); the operator's result if they refuse, else None with the computation
        started (in a thread if the bake allows it and `threaded`, else done here)."""
        Job.preparing = self
        try:
            may_thread = next(self.bake)
        except StopIteration as stop:
            return stop.value
        finally:
            Job.preparing = None
        Job.current = self
        if threaded and may_thread:
            self.thread = threading.Thread(target=self._compute, name="keyanim-bake", daemon=True)
            self.thread.keyanim_job = self
            self.thread.start()
        else:
            self._compute()
        return None

    def _compute(self) -> None:
        try:
            try:
                next(self.bake)
                outcome: tuple = ("write", None)
            except StopIteration as stop:
                outcome = ("result", stop.value)
        except Cancelled:
            outcome = ("cancelled", None)
        except BaseException as exc:  # a bug: re-raised in the main thread
            outcome = ("error", exc)
        self.outcome = outcome

    def running(self) -> bool:
        """Whether the computation is still going."""
        return self.thread is not None and self.thread.is_alive()

    def wait(self, seconds: Optional[float] = None) -> bool:
        """Wait for the computation up to `seconds`; True once it has ended."""
        if self.thread is not None:
            self.thread.join(seconds)
        return not self.running()

    def cancel(self) -> None:
        """Stop the computation: at its next progress step, or sooner at the thread's next Python instruction."""
        self.cancelled.set()
        thread = self.thread
        if thread is not None and thread.is_alive() and thread.ident is not None:
            ctypes.pythonapi.PyThreadState_SetAsyncExc(ctypes.c_ulong(thread.ident), ctypes.py_object(Cancelled))

    def handle(self, event_type: str, event_value: str) -> bool:
        """One window event: Esc or right-click cancels; True once the computation has ended."""
        if event_type in CANCEL_EVENTS and event_value == "PRESS":
            self.cancel()
        return not self.running()

    def finish(self) -> set:
        """After the computation (main thread): run the writes and return the bake's result; Cancelled if it
        was cancelled (nothing written), the thread's exception re-raised."""
        if Job.current is self:
            Job.current = None
        self.wait()
        kind, value = self.outcome if self.outcome is not None else ("cancelled", None)
        if kind == "cancelled" or (kind == "write" and self.cancelled.is_set()):
            self.bake.close()
            raise Cancelled
        if kind == "error":
            raise value
        if kind == "result":
            return value
        try:
            next(self.bake)
        except StopIteration as stop:
            return stop.value
        raise RuntimeError("a bake generator yields twice: before and after its computation")


@contextmanager
def _job_progress(job: Job) -> Iterator[Callable[[int], None]]:
    yield job.step


class BackgroundBake:
    """Mixin (first base) of operators with a `bake(context)` generator: `execute` runs it synchronously,
    `invoke` in the background with Esc to cancel. Inside `bake`, `self.progress(context, steps)` replaces
    `base.progress` (open it before `yield True`) and `self._fail` may be called from the thread."""

    def progress(self, context: bpy.types.Context, steps: int):
        """base.progress for a synchronous run; the job's counter for a computation in a thread."""
        job = Job.preparing
        if job is None:
            return base.progress(context, steps)
        job.total = max(int(steps), 1)
        return _job_progress(job)

    def _fail(self, reason: str) -> set[str]:
        job = getattr(threading.current_thread(), "keyanim_job", None)
        if job is not None:
            job.failure = reason
            return {"CANCELLED"}
        return super()._fail(reason)

    @guard.atomic
    def execute(self, context: bpy.types.Context) -> set[str]:
        bake = self.bake(context)
        try:
            next(bake)
            next(bake)
            next(bake)
        except StopIteration as stop:
            return stop.value
        raise RuntimeError("a bake generator yields twice: before and after its computation")

    def begin(self, context: bpy.types.Context) -> "Job | set[str]":
        """Run the checks and start the computation: the running Job, or the operator's result if refused."""
        job = Job(self.bake(context))
        try:
            refused = job.start()
        except ValueError as exc:
            return self._fail(str(exc))
        return job if refused is None else refused

    def background(self, context: bpy.types.Context) -> set[str]:
        """The bake computed in a thread, waited for here (no window to take Esc: a job's cancel() stops it)."""
        job = self.begin(context)
        return job if isinstance(job, set) else self.conclude(context, job)

    def invoke(self, context: bpy.types.Context, event: Any) -> set[str]:
        if Job.current is not None or context.window is None:
            return self.execute(context)
        job = self.begin(context)
        if isinstance(job, set):
            return job
        if job.thread is None:                  # computed here (it reads Blender data): nothing to wait for
            return self.conclude(context, job)
        wm = context.window_manager
        self._keyanim_job = job
        self._keyanim_timer = wm.event_timer_add(TIMER_S, window=context.window)
        wm.progress_begin(0, job.total)
        if context.workspace is not None:
            context.workspace.status_text_set(f"{self.bl_label}: computing (Esc to cancel)")
        wm.modal_handler_add(self)
        return {"RUNNING_MODAL"}

    def modal(self, context: bpy.types.Context, event: Any) -> set[str]:
        job = self._keyanim_job
        if not job.handle(event.type, event.value):
            if event.type == "TIMER":
                context.window_manager.progress_update(job.done)
            return {"RUNNING_MODAL"}   # other events are held: the data must not change under the bake
        wm = context.window_manager
        wm.event_timer_remove(self._keyanim_timer)
        wm.progress_end()
        if context.workspace is not None:
            context.workspace.status_text_set(None)
        return self.conclude(context, job)

    @guard.atomic
    def conclude(self, context: bpy.types.Context, job: Job) -> set[str]:
        """The end of a background bake (main thread): cancelled, refused by the computation, or written."""
        try:
            result = job.finish()
        except Cancelled:
            self.report({"WARNING"}, f"{self.bl_label}: cancelled, nothing changed")
            return {"CANCELLED"}
        if job.failure is not None:
            return super()._fail(job.failure)
        return result
