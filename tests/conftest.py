import os

# Two host devices so the sharded batch path is exercised (set before jax is imported).
os.environ.setdefault("XLA_FLAGS", "--xla_force_host_platform_device_count=2")

# Compiled XLA programs persist across test processes and runs (the two xdist workers compile
# the same quick experiments; a second run compiles nothing): JAX's own persistent cache,
# keyed by the program, JAX version and flags, so it cannot serve a stale program.
# $FISHJAX_TEST_JAX_CACHE overrides the directory ("" disables it, for a cold measurement).
_cache = os.environ.get("FISHJAX_TEST_JAX_CACHE",
                        os.path.join(os.path.expanduser("~"), ".cache", "fishjax", "jax-tests"))
if _cache:
    os.environ.setdefault("JAX_COMPILATION_CACHE_DIR", _cache)
    os.environ.setdefault("JAX_PERSISTENT_CACHE_MIN_COMPILE_TIME_SECS", "0")
    os.environ.setdefault("JAX_PERSISTENT_CACHE_MIN_ENTRY_SIZE_BYTES", "0")

# $FISHJAX_COUNT_COMPILES=DIR: each worker writes to DIR how many XLA programs it compiled and
# how many it loaded from the persistent cache (sum the files for the suite's count).
if os.environ.get("FISHJAX_COUNT_COMPILES"):
    import json

    import jax

    _counts = {"compiled": 0, "cache_hits": 0}

    def _on_duration(event, duration, **kwargs):
        if event == "/jax/core/compile/backend_compile_duration":
            _counts["compiled"] += 1

    def _on_event(event, **kwargs):
        if event == "/jax/compilation_cache/cache_hits":
            _counts["cache_hits"] += 1

    jax.monitoring.register_event_duration_secs_listener(_on_duration)
    jax.monitoring.register_event_listener(_on_event)

    def pytest_sessionfinish(session):
        out = os.environ["FISHJAX_COUNT_COMPILES"]
        os.makedirs(out, exist_ok=True)
        with open(os.path.join(out, f"{os.environ.get('PYTEST_XDIST_WORKER', 'main')}.json"), "w") as f:
            json.dump(_counts, f)


def pytest_collection_modifyitems(config, items):
    """Every test not marked ``slow`` is marked ``fast``: ``-m fast`` is the same tier as ``-m "not slow"``."""
    import pytest

    for item in items:
        if item.get_closest_marker("slow") is None:
            item.add_marker(pytest.mark.fast)
