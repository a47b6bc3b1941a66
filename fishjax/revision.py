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
"""
MODEL_REVISION = 3
#: revision -> the experiments it does not change (7.7's aquatic robot has none of revision 2's
#: changes: its physics, EEA and settings are as they were; its simulation became an
#: ``engine.Loop`` then, which agrees with the old ``lax.scan`` to float32 rounding, 3e-6 m).
UNAFFECTED = {2: frozenset({"7.7"}),
              3: frozenset({"3.10", "6.1", "6.2", "6.3", "6.4", "6.5", "6.6", "6.7",
                            "7.1", "7.2", "7.3", "7.4", "7.5", "7.6", "7.7", "8.1", "X.1"})}


def revision_of(summary: dict) -> int:
    """The model revision a run was computed on (1 for runs that did not record it)."""
    return int(summary.get("model_revision", 1))


def is_current(summary: dict) -> bool:
    """Was the run computed on the current model: its revision, or an earlier one whose later
    revisions all leave its experiment unchanged?"""
    return all(summary.get("id") in UNAFFECTED.get(r, ()) for r in range(revision_of(summary) + 1, MODEL_REVISION + 1))
