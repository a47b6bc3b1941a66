import os

# Two host devices so the sharded batch path is exercised (set before jax is imported).
os.environ.setdefault("XLA_FLAGS", "--xla_force_host_platform_device_count=2")
