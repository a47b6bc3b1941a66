"""One checkpoint format for every resumable search: the driver (:func:`.driver.run`), the EEA
(:meth:`.eea.EEA.run`) and mode discovery (``fishjax.modes.discover``).

A checkpoint is an ``.npz`` written atomically (tmp + ``os.replace``): the state pytree's leaves
(``leaf_<i>``, a typed PRNG key as its key data) with their paths (``leaf_paths``), the
generation (or round) reached, the run's keys, records (``rec_<name>``) and a fingerprint of
the run: named parts (``fingerprint_parts``, JSON) and the same joined by ``|``
(``fingerprint``). The parts hold an ``identity`` where the caller gives one: what else the run
depends on (the experiments pass the model revision, readings and settings,
``fishjax.experiments.common.identity``). :func:`restore` resumes only a checkpoint of the same
fingerprint and keys; anything else raises :class:`CheckpointError` naming the file and what
differs. The EEA's and mode discovery's checkpoints of an older fishjax (:func:`legacy`) record
no identity: they are refused, and a run's that is on the current model is rewritten in this
format once (``fishjax.reproduce.migrate``, ``python scripts/migrate_checkpoints.py``), which
also stamps the driver's checkpoints written before they recorded an identity."""
from __future__ import annotations

import dataclasses
import json
import os
import zipfile
import zlib
from collections.abc import Mapping
from typing import Any

import jax
import jax.numpy as jnp
import numpy as np

#: How a run may be told to start afresh instead.
AFRESH = "delete it, or run without resuming, to start afresh"


class CheckpointError(ValueError):
    """A checkpoint file that cannot be read (corrupt, truncated, not a checkpoint) or
    that belongs to another run; the message names the file."""


def reprs(obj) -> tuple[str, ...]:
    """The spellings a fingerprint part may hold for ``obj``: its repr, and for a dataclass the
    reprs without trailing fields left at their defaults (fields added after a checkpoint was
    written, which do not change what it computed). The first is what a new checkpoint holds."""
    out = [repr(obj)[:2000]]
    if dataclasses.is_dataclass(obj):
        shown = [f for f in dataclasses.fields(obj) if f.repr]
        for n in range(len(shown) - 1, -1, -1):
            f = shown[n]
            if f.default is dataclasses.MISSING or getattr(obj, f.name) != f.default:
                break
            kept = ", ".join(f"{g.name}={getattr(obj, g.name)!r}" for g in shown[:n])
            out.append(f"{type(obj).__qualname__}({kept})"[:2000])
    return tuple(out)


def _written(parts: Mapping) -> dict[str, str]:
    """The parts as a checkpoint holds them (the first spelling of each)."""
    return {k: v if isinstance(v, str) else v[0] for k, v in parts.items()}


def _raw(x):
    """A leaf as a NumPy array (a typed PRNG key as its key data)."""
    if jnp.issubdtype(getattr(x, "dtype", float), jax.dtypes.prng_key):
        x = jax.random.key_data(x)
    return np.asarray(x)


def _leaf_paths(state):
    return [jax.tree_util.keystr(path) for path, _ in jax.tree_util.tree_flatten_with_path(state)[0]]


def save_checkpoint(path: str | os.PathLike, state: Any, generation: int, run_keys: Any, extra: dict,
                    fingerprint: str | Mapping) -> None:
    """Atomic .npz write of the state pytree leaves (with their paths) + generation + keys +
    records ``extra`` + ``fingerprint`` (a string, or named parts: {name: text or a tuple of
    accepted spellings, the first written})."""
    parts = None if isinstance(fingerprint, str) else _written(fingerprint)
    text = fingerprint if parts is None else "|".join(parts.values())
    arrays = {f"leaf_{i}": _raw(x) for i, x in enumerate(jax.tree_util.tree_leaves(state))}
    arrays.update({f"rec_{k}": np.asarray(v) for k, v in extra.items()})
    if parts is not None:
        arrays["fingerprint_parts"] = np.str_(json.dumps(parts))
    tmp = f"{path}.tmp{os.getpid()}"
    with open(tmp, "wb") as fh:
        np.savez(fh, generation=np.int64(generation), keys=_raw(run_keys), fingerprint=np.str_(text),
                 leaf_paths=np.asarray(_leaf_paths(state), dtype=np.str_), **arrays)
    os.replace(tmp, path)


_UNREADABLE = (zipfile.BadZipFile, zlib.error, EOFError, ValueError, KeyError, OSError)
_NOT_DAMAGE = (FileNotFoundError, IsADirectoryError, PermissionError)  # already name the file


def _read_npz(path) -> dict:
    """Every array of the .npz at ``path`` (all read, so damage anywhere shows here)."""
    try:
        z = np.load(path, allow_pickle=False)
        if not isinstance(z, np.lib.npyio.NpzFile):
            raise ValueError("a .npy array, not an .npz archive")
        with z:
            return {k: z[k] for k in z.files}
    except _NOT_DAMAGE:
        raise
    except _UNREADABLE as e:
        # numpy's own message for a non-zip file is a hint about allow_pickle: not relevant
        why = "not an .npz (zip) archive" if "pickle" in str(e) else (str(e) or type(e).__name__)
        raise CheckpointError(f"checkpoint {path} is corrupt or truncated and cannot be read ({why}); {AFRESH}") from None


def _read(path) -> dict:
    """The checkpoint's arrays, refused unless it is one of this format."""
    z = _read_npz(path)
    missing = [k for k in ("generation", "keys", "fingerprint") if k not in z]
    if missing:
        old = "meta" in z or any(k.startswith(("leaf_", "state_")) for k in z)
        why = ("; it is an EEA or mode-discovery checkpoint of an older fishjax, which does not record the run it "
               "belongs to (model revision, readings, settings): migrate a run's that is on the current model with "
               f"python scripts/migrate_checkpoints.py DIR, or {AFRESH}") if old else ""
        raise CheckpointError(f"checkpoint {path} is not a fishjax.search checkpoint (no {', '.join(missing)}){why}")
    return z


def legacy(path: str | os.PathLike) -> dict | None:
    """The arrays of the checkpoint at ``path`` if it is in a format of an older fishjax (no
    generation, keys or fingerprint: the EEA's and mode discovery's before this module), None if
    it is in this one; :class:`CheckpointError` if it cannot be read. For their one-time migration
    (``EEA.migrate_legacy``, ``fishjax.modes.discovery.migrate_legacy``)."""
    z = _read_npz(path)
    return None if all(k in z for k in ("generation", "keys", "fingerprint")) else z


def _restore_state(path, z: dict, like_state):
    """The state in ``z`` with ``like_state``'s structure (module :func:`load_checkpoint`)."""
    leaves, treedef = jax.tree_util.tree_flatten(like_state)
    paths = _leaf_paths(like_state)
    n_saved = sum(1 for k in z if k.startswith("leaf_") and k[5:].isdigit())
    if "leaf_paths" in z:
        saved = {str(pth): i for i, pth in enumerate(z["leaf_paths"].tolist())}
    else:  # written before leaf paths were stored: the first n_saved leaves, in order
        saved = {pth: i for i, pth in enumerate(paths[:n_saved])}
    unknown = set(saved) - set(paths)
    if unknown or len(saved) != n_saved:
        raise CheckpointError(f"checkpoint {path} does not match this run's state (fields {sorted(unknown)})")
    new = []
    for pth, ref in zip(paths, leaves):
        if pth not in saved:
            if ".params" not in pth:
                raise CheckpointError(f"checkpoint {path} does not match this run (no state field {pth})")
            new.append(jnp.asarray(ref))
            continue
        arr, raw = z[f"leaf_{saved[pth]}"], _raw(ref)
        if arr.shape != raw.shape:
            raise CheckpointError(f"checkpoint {path} does not match this run ({pth}: {arr.shape} vs {raw.shape})")
        if not hasattr(ref, "dtype"):  # a Python number (a hyper-parameter)
            new.append(type(ref)(arr.item()))
        elif jnp.issubdtype(ref.dtype, jax.dtypes.prng_key):
            new.append(jax.random.wrap_key_data(jnp.asarray(arr, raw.dtype), impl=jax.random.key_impl(ref)))
        else:
            new.append(jnp.asarray(arr, dtype=jnp.asarray(ref).dtype))
    return jax.tree_util.tree_unflatten(treedef, new)


def _header(path, z: dict) -> tuple[int, str]:
    try:
        return int(z["generation"]), str(z["fingerprint"])
    except (TypeError, ValueError) as e:
        raise CheckpointError(f"checkpoint {path} is corrupt ({e})") from None


def load_checkpoint(path: str | os.PathLike, like_state: Any) -> tuple[Any, int, np.ndarray, dict, str]:
    """Return (state, generation, keys, records, fingerprint) with ``like_state``'s structure.

    Leaves are matched by their path in the state (positionally for checkpoints written
    before paths were stored). A state field the checkpoint lacks is taken from
    ``like_state`` only if it is a hyper-parameter (under ``.params``) added after the
    checkpoint was written (e.g. ``NSGA2Params.mutation_prob_individual``): the run's own
    value. Raises :class:`CheckpointError` naming the file if it is unreadable or does not
    fit this run."""
    z = _read(path)
    state = _restore_state(path, z, like_state)
    generation, fingerprint = _header(path, z)
    return state, generation, z["keys"], {k[4:]: v for k, v in z.items() if k.startswith("rec_")}, fingerprint


#: Why a checkpoint without an identity is refused by a run with one, and what to do.
_UNSTAMPED = (" (written before checkpoints recorded one: stamp a run's that is on the current model with "
              "python scripts/migrate_checkpoints.py DIR)")


def _differences(z: dict, saved: str, parts: Mapping) -> list[str]:
    """What differs between the checkpoint's fingerprint and this run's ``parts``."""
    if "fingerprint_parts" not in z:  # written before the parts were stored: the whole string
        this = "|".join(_written(parts).values())
        if saved == this:
            return []
        if this.startswith(saved + "|") and "identity" in parts:
            return [f"it records no identity, this run {_written(parts)['identity']!r}{_UNSTAMPED}"]
        names = list(parts)
        what = names[0] if len(names) == 1 else f"{', '.join(names[:-1])} or {names[-1]}"
        return [f"its {what} differ: saved {saved!r}, this run {this!r}"]
    try:
        old = json.loads(str(z["fingerprint_parts"]))
    except ValueError:
        old = None
    if not isinstance(old, dict):
        return [f"unreadable fingerprint parts {str(z['fingerprint_parts'])[:200]!r}"]
    out = []
    for name in list(parts) + [n for n in old if n not in parts]:
        ok = parts.get(name, ())
        ok = (ok,) if isinstance(ok, str) else tuple(ok)
        if old.get(name) not in ok:
            hint = _UNSTAMPED if name == "identity" and name not in old else ""
            out.append(f"{name}: saved {old.get(name, '(none)')!r}, this run {(ok or ('(none)',))[0]!r}{hint}")
    return out


def restore(path: str | os.PathLike, like_state: Any, fingerprint: Mapping, run_keys: Any) -> tuple[Any, int, dict]:
    """(state, generation, records) of the checkpoint at ``path`` if it belongs to this run: the
    same ``fingerprint`` parts (:func:`save_checkpoint`; an older string fingerprint must equal
    the parts joined by ``|``) and ``run_keys``. Else :class:`CheckpointError` naming the file
    and what differs."""
    z = _read(path)
    generation, saved = _header(path, z)
    diff = _differences(z, saved, fingerprint)
    if not np.array_equal(z["keys"], _raw(run_keys)):
        diff.append("its keys differ")
    if diff:
        raise CheckpointError(f"checkpoint {path} belongs to another run ({'; '.join(diff)}); {AFRESH}")
    state = _restore_state(path, z, like_state)
    return state, generation, {k[4:]: v for k, v in z.items() if k.startswith("rec_")}
