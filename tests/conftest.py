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
