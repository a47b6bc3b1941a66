"""The model's revision: bumped whenever the equations or a calibrated constant change.

Every run records it (``summary["model_revision"]``; runs from before it was recorded are
revision 1), and the report marks published results computed on an earlier revision, so a
reader sees which rows still describe the old model. Free of JAX (the report imports it).

Revisions (named in CHANGELOG.md, with the version that introduced each):

1. The first model (fishjax 0.1-0.4): eqs. 3.1-3.2 segment by segment, the servo's 1 rev/s
   rate limit on every robot, the 1e-9 kg m^2 coil rotor, MAX_POWER 9.86 mW, chapter-6 T_s
   down to 0.
2. Passive fin (0.5): passive reactive forces (``Fin.energy_consistent``), the chapter-3
   servo's 2.47 rad/s (no rate limit in chapters 4, 6, 7), the calibrated 8.4e-7 kg m^2 rotor,
   MAX_POWER 0.169 mW, T_s >= the 2 ms step, chapter 7's loops at 55 deg, and every drag
   coefficient re-fitted by scripts/calibrate.py.
3. Position-servo bracket (0.7): the chapter-3 servo's limit 2.47 -> 1.79 rad/s (the bracket of section 3.3.1
   for a position servo, docs/model.md "Servo"), the prototype's C_D and MAX_POWER re-fitted;
   the coil's rotor re-fitted on steady 5 Hz driving (8.4e-7 -> 2.27e-6 kg m^2, docs/chapter5.md)
   and the chapter-5 C_D with it. Only 3.1-3.9, chapter 4 (MAX_POWER's rule) and chapter 5 change.

Which experiments a revision changes is derived, not listed: a revision names the parts of the
model it changed (``CHANGED``), each experiment the parts it uses
(``@experiments.register(..., model=(...))``, beside its run; undeclared: every part), and an
experiment that reads another's output (``requires=``) uses that one's parts too. A run is
current when no later revision changed a part its experiment uses (:func:`is_current`).
"""
from __future__ import annotations

import ast
import functools
from pathlib import Path

MODEL_REVISION = 3
#: The parts of the model a revision changes and an experiment uses.
PARTS = {
    "fin": "the fin and the swimming equations every fish shares: reactive forces (eqs. 3.1-3.2), the joints' "
           "springs (eq. 3.3), the integrator",
    "servo_prototype_body": "chapter 3's servo prototype's body and its C_D (chapters 3 and 4)",
    "chapter3_servo": "the prototype's servo and its rate limit (chapter 3)",
    "simulink_servo": "the Simulink model's servo (chapters 4, 6, 7 and 8, X.1)",
    "max_power": "chapter 4's MAX_POWER, by its rule (docs/chapter4.md)",
    "electromagnetic_fish": "chapter 5's fish: the coil's rotor and the body's C_D",
    "mfac_fish_body": "chapter 6's body and its C_D",
    "mfac": "the MFAC controllers and the floor of their control period T_s",
    "chapter7_fish_body": "chapter 7's body and its C_D (3.10's and X.1's too)",
    "chapter7_loops": "chapter 7's loops: their amplitude (the C_D is fitted at it)",
    "aquatic": "7.7's pectoral-flipper robot: its equations, EEA and settings",
}
#: revision -> the parts it changed (a revision not listed changes every part). 7.7's aquatic
#: robot has none of revision 2's changes: its physics, EEA and settings are as they were; its
#: simulation became an ``engine.Loop`` then, which agrees with the old ``lax.scan`` to float32
#: rounding, 3e-6 m.
CHANGED = {2: frozenset(PARTS) - {"aquatic"},
           3: frozenset({"chapter3_servo", "servo_prototype_body", "max_power", "electromagnetic_fish"})}
assert all(parts <= set(PARTS) for parts in CHANGED.values()), "CHANGED names a part PARTS lacks"

_EXPERIMENTS = Path(__file__).resolve().parent / "experiments"


def _keyword(node: ast.Call, name: str, path: Path):
    for k in node.keywords:
        if k.arg == name:
            try:
                return ast.literal_eval(k.value)
            except ValueError:
                raise ValueError(f"{path}:{node.lineno}: register(..., {name}=...) must be a literal tuple of "
                                 "texts (fishjax.revision reads it without importing the experiments)") from None
    return None


@functools.cache
def declarations() -> dict[str, tuple[frozenset | None, tuple]]:
    """{experiment id: (the parts of the model it declares, or None: undeclared; the ids whose
    output it reads)}, as its ``@register(id, ..., model=..., requires=...)`` says: read from
    the experiments' source, so that the report knows them without importing the experiments
    (JAX, matplotlib); ``fishjax.experiments`` checks that it registers the same."""
    out = {}
    for path in sorted(_EXPERIMENTS.rglob("*.py")):
        for node in ast.walk(ast.parse(path.read_text(), str(path))):
            func = getattr(node, "func", None)
            if not (isinstance(node, ast.Call) and getattr(func, "id", getattr(func, "attr", None)) == "register"
                    and node.args and isinstance(node.args[0], ast.Constant) and isinstance(node.args[0].value, str)):
                continue
            model = _keyword(node, "model", path)
            out[node.args[0].value] = (None if model is None else frozenset(model),
                                       tuple(_keyword(node, "requires", path) or ()))
    return out


def parts_of(eid: str) -> frozenset:
    """The parts of the model experiment ``eid`` uses: its declaration's, with those of every
    experiment whose output it reads; every part for an undeclared or unknown experiment."""
    declared, seen, todo = declarations(), set(), [eid]
    parts = set()
    while todo:
        e = todo.pop()
        if e in seen:
            continue
        seen.add(e)
        model, requires = declared.get(e, (None, ()))
        parts |= set(PARTS) if model is None else model
        todo += requires
    return frozenset(parts)


def unaffected(r: int) -> frozenset:
    """The experiments revision ``r`` leaves unchanged: none of the parts it changed is theirs."""
    changed = CHANGED.get(r, frozenset(PARTS))
    return frozenset(e for e in declarations() if not parts_of(e) & changed)


def __getattr__(name):
    if name == "UNAFFECTED":  # revision -> the experiments it does not change (derived)
        return {r: unaffected(r) for r in range(2, MODEL_REVISION + 1)}
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


def revision_of(summary: dict) -> int:
    """The model revision a run was computed on (1 for runs that did not record it)."""
    return int(summary.get("model_revision", 1))


def is_current(summary: dict) -> bool:
    """Was the run computed on the current model: its revision, or an earlier one whose later
    revisions all leave its experiment unchanged?"""
    later = range(revision_of(summary) + 1, MODEL_REVISION + 1)
    return all(not parts_of(summary.get("id")) & CHANGED.get(r, frozenset(PARTS)) for r in later)
