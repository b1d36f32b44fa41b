"""What Kirin acts on, the greyed-button sentences, the one job at a time (progress, summary, the modal
worker-thread operator base) and take names and recent prompts — shared by every panel's operators.
"""
from __future__ import annotations

import re
import threading
import time

import bpy

from kirin_core.errors import KirinError


# ---- what Kirin acts on ------------------------------------------------------------------------------------------
def _selected(context) -> list:
    sel = getattr(context, "selected_objects", None)
    if sel is None:
        view_layer = getattr(context, "view_layer", None)
        sel = [o for o in view_layer.objects if o.select_get()] if view_layer is not None else []
    return list(sel)


def scripted() -> bool:
    """Background mode (``blender -b``, the PyPI bpy module): nobody sees a selection, and scripts set only the active
    object or pass a file to Auto-Rig. (A function, so tests can ask for the interactive rules: its callers in the other
    operator modules look it up through this module, so one patch here serves them all.)"""
    return bool(bpy.app.background)


def kirin_target(context):
    """The object Kirin acts on: the active object when it is selected, else the only selected object, else None.
    In background mode (:func:`scripted`) the active object counts as it is."""
    obj = getattr(context, "active_object", None)
    if obj is not None and (obj.select_get() or scripted()):
        return obj
    sel = _selected(context)
    return sel[0] if len(sel) == 1 else None


def rig_object(obj):
    """The armature ``obj`` is or is skinned to (its Armature modifier's, else its parent), Kirin's or not; else
    None."""
    if obj is not None and obj.type == "MESH":
        mod = next((m for m in obj.modifiers if m.type == "ARMATURE" and m.object is not None), None)
        obj = mod.object if mod is not None else obj.parent
    return obj if obj is not None and obj.type == "ARMATURE" else None


def armature_of(obj):
    """The Kirin armature ``obj`` is or is skinned to (35 bones named as the joints), else None."""
    from ..blender_io import JOINT_NAMES
    obj = rig_object(obj)
    if obj is None or not all(n in obj.data.bones for n in JOINT_NAMES):
        return None
    return obj


def kirin_armature(context):
    """The Kirin armature the user means: the target armature, or the armature of the target skinned mesh."""
    return armature_of(kirin_target(context))


def skinned_meshes(arm):
    return [o for o in arm.children if o.type == "MESH"] + [
        o for o in bpy.data.objects if o.type == "MESH" and o.parent != arm
        and any(m.type == "ARMATURE" and m.object == arm for m in o.modifiers)]


NEED_RIG = "Select a Kirin rig or its mesh (Auto-Rig a mesh or Add Template first)."
NEED_MESH = "Select the animal's mesh (or Import… one) to auto-rig it."


def rig_target_problem(context) -> str | None:
    """Why Auto-Rig cannot run on the current target (one sentence), or None."""
    obj = kirin_target(context)
    if obj is None:
        return NEED_MESH
    if armature_of(obj) is not None:
        return f"{obj.name!r} is already rigged by Kirin; select an unrigged mesh."
    from .. import autorig
    try:
        autorig.check_rig_target(obj)
    except KirinError as exc:
        return str(exc)
    return None


# ---- the one job at a time: progress, summary --------------------------------------------------------------------
# The running long operator's progress, read by the panels (the modal operator refreshes it every timer tick);
# ``tick`` is when it was last refreshed, so a job whose operator Blender dropped (a file load) does not stay busy.
JOB: dict = {}
# The last run's progress trace [(seconds since start, fraction, message)], kept for tests and measurements; and
# when the last Esc reached a Kirin modal operator (time.perf_counter()), for the Esc-latency measurement.
LAST_TRACE: list = []
LAST_ESC: list = []


def busy(context=None) -> str | None:
    """The sentence that greys the long operators while another Kirin job runs, or None."""
    if JOB and time.monotonic() - JOB.get("tick", 0.0) < 2.0:
        return f"Kirin is busy with {JOB['kind']} ({100 * JOB['fraction']:.0f} %); wait, or press Esc to cancel it."
    return None


# The last poll sentence of each operator (the panels repeat it under a greyed button).
POLL_WHY: dict[str, str] = {}


NO_SCENE = "There is no scene with Kirin settings."


def scene_props(context):
    """The scene's Kirin settings, or None (no scene, or the add-on's properties not registered)."""
    return getattr(context.scene, "kirin", None) if context.scene is not None else None


class _NeedsScene:
    """An operator that needs only Kirin's scene settings: greyed, with the reason, where the scene has none."""

    @classmethod
    def poll(cls, context):
        if scene_props(context) is None:
            return _poll_fail(cls, NO_SCENE)
        return True


def _poll_fail(cls, message: str) -> bool:
    """A failed poll with its reason: the tooltip of the greyed button (Blender 3.0+) and :data:`POLL_WHY`."""
    POLL_WHY[cls.bl_idname] = message
    if hasattr(cls, "poll_message_set"):
        cls.poll_message_set(message)
    return False


def set_summary(context, kind: str, lines: list[str], level: str = "INFO") -> None:
    """The last run's summary for the panels: stays until the next run (saved with the file; undone with it)."""
    p = getattr(context.scene, "kirin", None)
    if p is None:
        return
    p.last_kind, p.last_level, p.last_summary = kind, level, "\n".join(line for line in lines if line)


def progress_bar_text(fraction: float, width: int = 20) -> str:
    """A text progress bar for Blender versions without ``UILayout.progress`` (before 4.0)."""
    n = int(round(max(0.0, min(1.0, fraction)) * width))
    return "[" + "#" * n + "-" * (width - n) + f"] {100 * fraction:.0f} %"


def _redraw_panels() -> None:
    wm = bpy.context.window_manager
    for win in getattr(wm, "windows", []):
        for area in win.screen.areas:
            if area.type == "VIEW_3D":
                for region in area.regions:
                    if region.type == "UI":
                        region.tag_redraw()


# Least seconds between two progress redraws (panel, status bar, window progress). Each redraw costs the main thread
# (and, with software OpenGL, the CPU the worker needs); Esc is still handled on every 0.1 s tick.
REDRAW_INTERVAL = 0.1


class _Cancelled(Exception):
    pass


class _Progress:
    """Thread-safe progress of one job: ``report(fraction, message)`` from the worker (raises :class:`_Cancelled`
    once Esc was pressed), read by the timer tick. Fractions never go back; every change is traced."""

    def __init__(self, lo: float = 0.0, hi: float = 1.0):
        self.fraction, self.message, self.cancel = 0.0, "starting", False
        self.t0 = time.perf_counter()
        self.lo, self.hi = lo, hi
        self.trace = LAST_TRACE
        self.trace.clear()

    def span(self, lo: float, hi: float) -> "_Progress":
        """Map the following reports' 0…1 onto lo…hi of the whole job."""
        self.lo, self.hi = lo, hi
        return self

    def report(self, fraction: float, message: str) -> None:
        if self.cancel:
            raise _Cancelled()
        f = self.lo + (self.hi - self.lo) * max(0.0, min(1.0, float(fraction)))
        self.fraction = max(self.fraction, f)
        self.message = message
        self.trace.append((time.perf_counter() - self.t0, self.fraction, message))

    @property
    def elapsed(self) -> float:
        return time.perf_counter() - self.t0


class _ModalProgress:
    """The modal half shared by the long operators (Auto-Rig, Generate, Rodin): a 0.1 s timer drives the panel's
    progress bar, Blender's window progress and the status line while the work runs in a worker thread; Esc
    (handled first, before anything else in the tick) cancels; ``_stop`` takes all of it down again."""

    _kind = "Kirin"

    def _start_worker(self, context, result: dict, key: str, job) -> set:
        """Run ``job()`` in a worker thread, its value stored as ``result[key]`` (an error as ``result["error"]``,
        reported by the main thread; a cancel leaves both unset), and go modal."""
        def work():
            try:
                result[key] = job()
            except _Cancelled:
                pass
            except Exception as exc:  # reported in the main thread
                result["error"] = exc

        self._thread = threading.Thread(target=work, daemon=True)
        self._thread.start()
        return self._begin_modal(context)

    def _tick(self, context, event, kind: str, on_cancel, esc: bool = True) -> set | None:
        """The modal tick's shared half: Esc cancels (where ``esc``), other events pass through, a running worker
        shows its progress. None once the worker is done: the caller then finishes the job."""
        prog = self._prog
        if esc and event.type == "ESC" and event.value == "PRESS":
            return self._cancel(context, prog, kind, on_cancel)
        if event.type != "TIMER":
            return {"PASS_THROUGH"}
        if self._thread.is_alive():
            self._show(context, prog.fraction, prog.message)
            return {"RUNNING_MODAL"}
        return None

    def _begin_modal(self, context) -> set:
        wm = context.window_manager
        wm.progress_begin(0, 1000)
        self._timer = wm.event_timer_add(0.1, window=context.window)
        wm.modal_handler_add(self)
        JOB.clear()
        JOB.update(kind=self._kind, fraction=0.0, message="starting", tick=time.monotonic())
        return {"RUNNING_MODAL"}

    def _stop(self, context) -> None:
        wm = context.window_manager
        if getattr(self, "_timer", None) is not None:
            wm.event_timer_remove(self._timer)
            self._timer = None
        wm.progress_end()
        if context.workspace is not None:
            context.workspace.status_text_set(None)
        JOB.clear()
        _redraw_panels()

    def _show(self, context, fraction: float, message: str) -> None:
        """One timer tick's feedback: the panel's bar, the window progress and the status line."""
        fraction = max(0.0, min(1.0, float(fraction)))
        shown = (int(1000 * fraction), message)
        JOB.update(kind=self._kind, fraction=fraction, message=message, tick=time.monotonic())
        now = time.monotonic()
        if shown == getattr(self, "_shown", None) or now - getattr(self, "_shown_at", 0.0) < REDRAW_INTERVAL:
            return                                        # nothing new, or shown just now: no redraw
        self._shown, self._shown_at = shown, now
        context.window_manager.progress_update(shown[0])
        if context.workspace is not None:
            context.workspace.status_text_set(f"Kirin {self._kind}: {100 * fraction:.0f} % — {message} "
                                              "(Esc to cancel)")
        _redraw_panels()

    def _cancel(self, context, prog: "_Progress", what: str, discard) -> set:
        """Esc: the worker is told to stop at its next step (nothing waits for it), the feedback is taken down,
        ``discard()`` undoes what the run had made so far, and the panel says nothing was changed."""
        LAST_ESC[:] = [time.perf_counter()]
        prog.cancel = True
        self._stop(context)
        discard()
        self.report({"INFO"}, f"{what} cancelled; nothing was changed.")
        set_summary(context, what, [f"{what} cancelled after {prog.elapsed:.1f} s; nothing was changed."], "INFO")
        return {"CANCELLED"}

    def _report_failure(self, context, err, what: str, elapsed: float) -> set:
        """The worker's error as one sentence (a KirinError says it itself); the operator is cancelled."""
        if isinstance(err, KirinError):
            msg = str(err)
        else:
            msg = f"{what} failed: {type(err).__name__}: {err}"
        self.report({"ERROR"}, msg)
        set_summary(context, what, [f"{what} failed after {elapsed:.1f} s:", msg], "ERROR")
        return {"CANCELLED"}


def _sync_progress(context, prog: _Progress):
    """A progress function for the synchronous paths (background mode, scripts): window progress + trace."""
    wm = context.window_manager

    def report(fraction, message):
        prog.report(fraction, message)
        wm.progress_update(int(1000 * prog.fraction))
    return report


# ---- take names and recent prompts -------------------------------------------------------------------------------
_NAME_SKIP = {"a", "an", "the"}
TAKE_WORDS = 5


def take_base(prompt: str) -> str:
    """The readable part of a take's name: the prompt's first words, letters and digits only (any script),
    lower case, articles left out, joined by underscores ("The stag trots forward, then…" → stag_trots_forward_then…)."""
    words = [w.lower() for w in re.findall(r"[^\W_]+", prompt or "")]
    words = [w for w in words if w not in _NAME_SKIP] or words
    return "_".join(words[:TAKE_WORDS]) or "image"


def take_names(prompt: str, seed: int, count: int, taken=None) -> list[str]:
    """``count`` unique take names for one Generate: ``<words>_s<seed>`` (``_v1``, ``_v2``… for variations), then
    ``_2``, ``_3``… where a name is already used (``taken``: default every action's name) — never Blender's ``.001``."""
    taken = set(a.name for a in bpy.data.actions) if taken is None else set(taken)
    base = f"{take_base(prompt)}_s{int(seed)}"
    out = []
    for k in range(count):
        out.append(unique_name(base + (f"_v{k + 1}" if count > 1 else ""), taken))
        taken.add(out[-1])
    return out


def unique_name(name: str, taken) -> str:
    """``name``, or ``name_2``, ``name_3``… — the first not in ``taken``."""
    unique, n = name, 2
    while unique in taken:
        unique, n = f"{name}_{n}", n + 1
    return unique


RECENT_PROMPTS = 10


def remember_prompt(props, prompt: str) -> None:
    """Put ``prompt`` at the top of the scene's recent prompts (no duplicates, at most :data:`RECENT_PROMPTS`)."""
    prompt = " ".join((prompt or "").split())
    if not prompt:
        return
    rec = props.recent_prompts
    for i in reversed(range(len(rec))):
        if rec[i].text == prompt:
            rec.remove(i)
    item = rec.add()
    item.text = prompt
    rec.move(len(rec) - 1, 0)
    while len(rec) > RECENT_PROMPTS:
        rec.remove(len(rec) - 1)
