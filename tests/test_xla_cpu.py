"""The sequential CPU schedule the hystjax command selects (hystjax.xla_cpu)."""

import subprocess
import sys

from hystjax.xla_cpu import SEQUENTIAL_SCHEDULE, prefer_sequential_schedule


def test_the_flag_is_added_once_and_a_users_choice_is_kept():
    env = {}
    assert prefer_sequential_schedule(env) and env["XLA_FLAGS"] == SEQUENTIAL_SCHEDULE
    assert not prefer_sequential_schedule(env) and env["XLA_FLAGS"] == SEQUENTIAL_SCHEDULE
    env = {"XLA_FLAGS": "--xla_force_host_platform_device_count=2"}
    assert prefer_sequential_schedule(env)
    assert env["XLA_FLAGS"] == f"--xla_force_host_platform_device_count=2 {SEQUENTIAL_SCHEDULE}"
    env = {"XLA_FLAGS": "--xla_cpu_enable_concurrency_optimized_scheduler=true"}
    assert not prefer_sequential_schedule(env)
    assert env["XLA_FLAGS"] == "--xla_cpu_enable_concurrency_optimized_scheduler=true"


def test_xla_accepts_the_flag():
    """XLA stops the process on a flag it does not know; a computation with the flag set runs."""
    code = "import jax.numpy as jnp; print(float(jnp.arange(3.0).sum()))"
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=False,
                         env={"XLA_FLAGS": SEQUENTIAL_SCHEDULE, "PATH": ""}, timeout=120)
    assert out.returncode == 0, out.stderr
    assert out.stdout.strip() == "3.0"
